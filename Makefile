# lightlab: the two commands a user needs. Each one prepares the machine first (scripts/setup.sh):
# system libraries, a virtual environment in .venv, the package and its extras.
#
#   make report    the validation report: reports/latest/index.html and results.json
#   make test      run the regression suite (pytest, doctests included)
#   make test-fast the fast tier: no Mitsuba renders, no browser, no wheel build (tests/conftest.py says which)
#   make doctor    check the environment a validation run depends on (Mitsuba variants, libLLVM)

VENV ?= .venv
PYTEST_ARGS ?=

REPORT_ARGS ?=

.PHONY: report doctor test test-fast setup clean

setup:
	@scripts/setup.sh test,distributed

report: setup
	@mkdir -p reports
	$(VENV)/bin/lightlab report $(REPORT_ARGS)

doctor: setup
	$(VENV)/bin/lightlab doctor

test: setup
	$(VENV)/bin/python -m pytest $(PYTEST_ARGS)

test-fast: setup
	$(VENV)/bin/python -m pytest -m "not mitsuba and not slow" $(PYTEST_ARGS)

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info
