# @NAME@ against the paper's plant in CI: rebuild the FMU, run the scenario tests, keep
# the JUnit report and the runs' figures.
name: cosim
on: [push, pull_request]
env:
  FLEXPM_COSIM: "flexpm-cosim[test]"
jobs:
  scenarios:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: install flexpm-cosim
        # the plant and environments are its FMUs, built on first use; FLEXPM_COSIM says
        # where your CI takes it from (a package index, a wheel, or git+URL of your copy)
        run: pip install "$FLEXPM_COSIM"
      - name: rebuild @NAME@.fmu
        run: python build.py
      - name: scenario tests
        run: python -m pytest --cosim-out=results --junitxml=reports/pytest.xml
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: cosim-results
          path: |
            results/
            reports/
