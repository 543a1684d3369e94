# The two commands of the README. Each does all its own set-up (.venv, dependencies, the FMU).
.PHONY: reproduce test setup

reproduce:  ## build the FMU, run the paper's three studies, write figures and tables to results/
	bash ci/reproduce.sh

test:  ## the whole test suite, as CI runs it
	bash ci/test.sh

setup:  ## only the set-up: .venv, dependencies, the FMU
	bash ci/setup.sh
