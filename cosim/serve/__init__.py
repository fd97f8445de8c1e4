"""The browser workbench (``cosim serve``): choose a scenario, run it free or in real time,
watch it live (plots, the mechanism), steer it (overrides) and keep every run as a normal
run. A layer above the public API, as the command line is: :mod:`cosim.serve.app` the web
server, :mod:`cosim.serve.runs` the runs it steps, ``static/`` the page."""
