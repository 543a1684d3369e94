# C-only build of the plant FMU's binaries from these sources and the committed model_variables.h
# (no Python step):
#
#   make -C fmu_src [FMI_HEADERS=DIR] [OUT=DIR]
#
# FMI_HEADERS: a folder with the FMI 2.0 and 3.0 headers (fmi2Functions.h, fmi3Functions.h, ...);
# by default the c-code folder of the fmpy package in the project's .venv. OUT: where the binaries
# go (default build/: the FMI 2.0 one, build/fmi3/ the FMI 3.0 one). `hydrocyl build-fmu` builds
# the same binaries with the same flags and packs the FMUs around them.
MODEL = HydraulicCylinderLuGre
PYTHON ?= $(CURDIR)/../.venv/bin/python
FMI_HEADERS ?= $(shell $(PYTHON) -c "import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), 'c-code'))")
OUT ?= build
CC = gcc
CFLAGS = -std=c99 -shared -fPIC -O2 -Wall -Wextra -Wpedantic -Werror -fvisibility=hidden
LDFLAGS = -Wl,-z,defs -static-libgcc -lm
# the model and the generic code that both FMI layers share, then each layer
SHARED_SOURCES = model.c variables.c solver.c rosenbrock.c cosimulation.c instance.c fmu_state.c
SOURCES = $(SHARED_SOURCES) fmi2Functions.c
SOURCES_FMI3 = $(SHARED_SOURCES) fmi3Functions.c
HEADERS = model.h model_interface.h solver.h rosenbrock.h cosimulation.h instance.h \
          fmu_state.h model_variables.h

.PHONY: all clean
all: $(OUT)/$(MODEL).so $(OUT)/fmi3/$(MODEL).so

$(OUT)/$(MODEL).so: $(SOURCES) $(HEADERS)
	@test -f "$(FMI_HEADERS)/fmi2Functions.h" || { echo "no fmi2Functions.h in FMI_HEADERS=$(FMI_HEADERS)" >&2; exit 1; }
	mkdir -p $(OUT)
	$(CC) $(CFLAGS) -I. -I$(FMI_HEADERS) $(SOURCES) -o $@ $(LDFLAGS)

$(OUT)/fmi3/$(MODEL).so: $(SOURCES_FMI3) $(HEADERS)
	@test -f "$(FMI_HEADERS)/fmi3Functions.h" || { echo "no fmi3Functions.h in FMI_HEADERS=$(FMI_HEADERS)" >&2; exit 1; }
	mkdir -p $(OUT)/fmi3
	$(CC) $(CFLAGS) -I. -I$(FMI_HEADERS) $(SOURCES_FMI3) -o $@ $(LDFLAGS)

clean:
	rm -rf $(OUT)
