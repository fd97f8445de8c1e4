"""FlexibleManipulator: the FMI 2.0 co-simulation slave of the plant (fmus/plant/model.py).

It only registers variables and copies them in and out of the model layer: every number of
the physics lives in fmus/plant/. Ports follow the contract of fmus/common/ports.py.
"""
import math
import operator

from pythonfmu.enums import Fmi2Status

from fmus.common.fmi_slave import ModelError, SlaveBase, snapped_step
from fmus.common.geometry import BeamData, Geometry
from fmus.plant import fast
from fmus.plant.model import OUTPUT_NAMES, Plant
from fmus.plant.parameters import CROSS, PARAMETERS
from fmus.plant.params import PlantParams

# The defaults are taken once, at import, while the FMU's resources (the design's default
# geometry file) certainly exist: an importer may delete an instance's unzip folder while the
# module stays imported (FMPy's extract + rmtree per instance), and a later Geometry.default()
# would then fall back silently to the class defaults.
_DEFAULTS = PlantParams()
_WARNED = False  # the warning that the C step is unavailable was logged


class FlexibleManipulator(SlaveBase):
    #: do_step's fast path on the C step (False: SlaveBase.do_step always; for
    #: benchmarks/bench_pythonfmu_step.py and the tests that hold the two paths equal)
    FAST_STEP = True
    DESCRIPTION = ("Flexible parallel manipulator (Madani & Moallem 2011): closed chain with a "
                   "flexible last link, encoders and a 6-axis force/torque sensor")
    DEFAULT_EXPERIMENT = dict(start=0.0, stop=1.0, step=0.002)

    # the outputs as one list, self._y: the C step's output list becomes it whole
    LISTED_OUTPUTS = OUTPUT_NAMES

    def __init__(self, **kw):
        super().__init__(**kw)
        defaults = _DEFAULTS
        self.add_parameters(PARAMETERS, CROSS)  # fmus/plant/parameters.py
        # ports; the outputs start at their values for the default parameters
        self.gap, self.normal_y = 1.0, 1.0
        self.plant = Plant(defaults)
        self._copy_outputs()
        # the law point starts at the initial tip: an unconnected law is at the plant's tip
        self.law_x, self.law_y = self.tip_x, self.tip_y
        self.gap_slope = 0.0  # unconnected: a flat surface (an environment without the port)
        self.add_ports("plant")
        if [n for n, _ in self._real_outputs] != list(OUTPUT_NAMES):
            raise RuntimeError("the plant's Real outputs are registered in another order than "
                               "fmus/plant/model.py's OUTPUT_NAMES: make them agree")

    def _params(self) -> PlantParams:
        values = {p.name: getattr(self, p.name) for p in PARAMETERS}
        values["hold_arm"] = bool(self.hold_arm)
        values["contact_coupling"] = str(self.contact_coupling)
        return PlantParams.from_values(**values)

    def _copy_outputs(self) -> None:
        out = self.plant.outputs
        self._y = [out[n] for n in OUTPUT_NAMES]
        self._outvec = None

    def setup(self):
        self.plant = Plant(self._params())
        self._copy_outputs()
        self._io_of = operator.attrgetter(*fast.IO_INPUTS)
        self._h_step = self._h_snapped = None  # the importer's step size and it snapped
        global _WARNED
        if self.plant.c_stepper is None and not _WARNED:
            _WARNED = True  # once per process: the numpy path is correct, only slower
            self.log(f"{self.instance_name}: the plant's C step is unavailable "
                     f"({fast.unavailable_reason()}); stepping with the numpy reference "
                     "(about 15x slower)", Fmi2Status.warning)

    def do_step(self, current_time, step_size):
        # The hot path of the PythonFMU plant: one C-level read of the inputs, one ctypes
        # call (the law re-based and the step taken in C), one update of the outputs. The C
        # step checks its inputs itself and leaves its state untouched when it refuses them,
        # so only a step that succeeded is finished here; anything else (a refusal, a bad
        # input, the numpy path, a call out of sequence) is taken by SlaveBase.do_step,
        # which names what was wrong.
        plant = self.plant
        if not (self.FAST_STEP and plant.c_stepper is not None and self._stepping
                and 0.0 < step_size < math.inf and current_time + step_size < math.inf):
            return super().do_step(current_time, step_size)
        inputs = self._io_of(self)
        if not math.isfinite(sum(inputs)):  # (a number that is not a float too)
            return super().do_step(current_time, step_size)
        if step_size != self._h_step:  # (importers keep one step size: snap it once)
            self._h_step, self._h_snapped = step_size, snapped_step(step_size)
        try:
            vals = plant.step_io(inputs, self._h_snapped)
        except Exception:  # noqa: BLE001 - nothing stepped: the checked path says why
            return super().do_step(current_time, step_size)
        self._y = vals  # the C step's outputs are the Real outputs, in order
        return self._fast_step_done(current_time, vals, vals)

    def step(self, t, h):
        plant = self.plant
        vals = plant.step_values(self.tau1, self.tau2, self.tau3, self.tau4, self.gap,
                                 self.normal_x, self.normal_y, self.stiffness, self.damping,
                                 self.friction_coefficient, self.cutting_force, h, self.law_x,
                                 self.law_y, self.gap_slope)
        if vals is None:  # the numpy path
            self._copy_outputs()
        else:
            self._y = vals

    def get_internal_state(self):
        return self.plant.get_state()

    def set_internal_state(self, state):
        if not isinstance(state, dict) or "state" not in state:
            raise ModelError("FMU state is not a FlexibleManipulator state")
        self.plant.set_state(state)
        self._copy_outputs()


__all__ = ["FlexibleManipulator", "OUTPUT_NAMES", "Geometry", "BeamData"]
