#!/usr/bin/env bash
# The main job: set up, build the FMU, reproduce the paper's Figs. 1-3 into results/.
set -euo pipefail
cd "$(dirname "$0")/.."

bash ci/setup.sh
.venv/bin/hydrocyl reproduce --out "${OUT:-results}"
