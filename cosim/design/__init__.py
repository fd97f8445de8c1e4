"""GII link-length design of the closed chain: model layer, plain numpy/scipy.

- ``gii``: the task region, the kinematic and tip-force isotropy indices (vectorised over
  geometries and region poses), the design limits;
- ``optimise``: bounds, settings and the constrained global minimax (DE + SLSQP);
- ``parameter_file``: the JSON the plant and the controller read as their default geometry;
- ``figure``: the conditioning map (matplotlib, imported only when plotting).
"""
