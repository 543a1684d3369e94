# C-only build of a model's FMU binaries from the generic FMI layer (generic/), the model's folder
# and its committed model_variables.h (no Python step):
#
#   make -C fmu_src [MODEL=IDENTIFIER | MODEL_DIR=DIR] [FMI_HEADERS=DIR] [OUT=DIR]
#
# MODEL: the model identifier, whose folder beside generic/ holds the model (default the plant);
# MODEL_DIR: the model's folder elsewhere (its name is the identifier). FMI_HEADERS: a folder with
# the FMI 2.0 and 3.0 headers (fmi2Functions.h, fmi3Functions.h, ...); by default the c-code
# folder of the fmpy package in the project's .venv. OUT: where the binaries go (default build/:
# the FMI 2.0 one, build/fmi3/ the FMI 3.0 one). `hydrocyl build-fmu` builds the same binaries
# with the same flags and packs the FMUs around them.
MODEL ?= HydraulicCylinderLuGre
MODEL_DIR ?= $(MODEL)
IDENTIFIER = $(notdir $(abspath $(MODEL_DIR)))
PYTHON ?= $(CURDIR)/../.venv/bin/python
FMI_HEADERS ?= $(shell $(PYTHON) -c "import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), 'c-code'))")
OUT ?= build
CC = gcc
CFLAGS = -std=c99 -shared -fPIC -O2 -fno-math-errno -Wall -Wextra -Wpedantic -Werror -fvisibility=hidden
LDFLAGS = -Wl,-z,defs -static-libgcc -lm
# the model's files, the generic code that both FMI layers share, then each layer
MODEL_SOURCES = $(wildcard $(MODEL_DIR)/*.c)
MODEL_HEADERS = $(wildcard $(MODEL_DIR)/*.h)
SHARED_SOURCES = $(MODEL_SOURCES) $(addprefix generic/,variables.c solver.c rosenbrock.c \
                 cosimulation.c instance.c fmu_state.c)
SOURCES = $(SHARED_SOURCES) generic/fmi2Functions.c
SOURCES_FMI3 = $(SHARED_SOURCES) generic/fmi3Functions.c
HEADERS = $(MODEL_HEADERS) $(wildcard generic/*.h)
INCLUDES = -I$(MODEL_DIR) -Igeneric -I$(FMI_HEADERS)

.PHONY: all clean
all: $(OUT)/$(IDENTIFIER).so $(OUT)/fmi3/$(IDENTIFIER).so

$(OUT)/$(IDENTIFIER).so: $(SOURCES) $(HEADERS)
	@test -f "$(MODEL_DIR)/model_variables.h" || { echo "no model_variables.h in $(MODEL_DIR): run hydrocyl build-fmu --write-header" >&2; exit 1; }
	@test -f "$(FMI_HEADERS)/fmi2Functions.h" || { echo "no fmi2Functions.h in FMI_HEADERS=$(FMI_HEADERS)" >&2; exit 1; }
	mkdir -p $(OUT)
	$(CC) $(CFLAGS) $(INCLUDES) $(SOURCES) -o $@ $(LDFLAGS)

$(OUT)/fmi3/$(IDENTIFIER).so: $(SOURCES_FMI3) $(HEADERS)
	@test -f "$(MODEL_DIR)/model_variables.h" || { echo "no model_variables.h in $(MODEL_DIR): run hydrocyl build-fmu --write-header" >&2; exit 1; }
	@test -f "$(FMI_HEADERS)/fmi3Functions.h" || { echo "no fmi3Functions.h in FMI_HEADERS=$(FMI_HEADERS)" >&2; exit 1; }
	mkdir -p $(OUT)/fmi3
	$(CC) $(CFLAGS) $(INCLUDES) $(SOURCES_FMI3) -o $@ $(LDFLAGS)

clean:
	rm -rf $(OUT)
