#!/usr/bin/env bash
# Build msgs/ (grasp_msgs) with plain cmake against the venv and install it into the
# venv prefix, so `from grasp_msgs.srv import ...` works with no environment set.
# Idempotent: skipped when the installed package is newer than every file in msgs/.
set -euo pipefail
VENV=${1:-.venv}
VENV=$(cd "$VENV" && pwd)
ROOT=$(cd "$(dirname "$0")/.." && pwd)
STAMP="$VENV/.grasp_msgs.stamp"
if [ -f "$STAMP" ] && [ -z "$(find "$ROOT/msgs" -newer "$STAMP" -type f)" ]; then
  exit 0
fi
BUILD="$ROOT/build/msgs"
mkdir -p "$BUILD"
echo "building grasp_msgs into $VENV ..."
export PATH="$VENV/bin:$PATH"
cmake -S "$ROOT/msgs" -B "$BUILD" -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=OFF \
  -DCMAKE_PREFIX_PATH="$VENV" -DCMAKE_INSTALL_PREFIX="$VENV" \
  -DPython3_EXECUTABLE="$VENV/bin/python" -DPython3_FIND_VIRTUALENV=ONLY > "$BUILD/cmake.log" 2>&1 \
  || { tail -40 "$BUILD/cmake.log"; exit 1; }
cmake --build "$BUILD" -j2 > "$BUILD/build.log" 2>&1 || { tail -40 "$BUILD/build.log"; exit 1; }
cmake --install "$BUILD" > "$BUILD/install.log" 2>&1 || { tail -40 "$BUILD/install.log"; exit 1; }
"$VENV/bin/python" -c "from grasp_msgs.srv import PlanGrasp, CheckState; from grasp_msgs.msg import StageRejection, ResultCode; from grasp_msgs.action import PlanGrasp" \
  || { echo "grasp_msgs built but does not import"; exit 1; }
touch "$STAMP"
echo "grasp_msgs installed"
