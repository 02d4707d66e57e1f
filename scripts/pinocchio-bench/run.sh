#!/usr/bin/env bash
# Local, optional: compare `spin-sa bench` with Pinocchio (C++, -O3) on the same URDF in the same
# run. Needs Pinocchio from PyPI (`pin`, ~1 GB, in its own venv) and Eigen's headers
# and urdfdom's (Debian: libeigen3-dev liburdfdom-headers-dev; Pinocchio's MJCF
# parser header includes its URDF header). Not part of ./scripts/test or CI.
#   PIN_VENV=/path/to/venv scripts/pinocchio-bench/run.sh [ROBOT.urdf] [SAMPLES]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$here/../.."
robot="${1:-$repo/robots/panda.urdf}"
samples="${2:-2000}"
venv="${PIN_VENV:?set PIN_VENV to a venv with: pip install pin}"
prefix="$(echo "$venv"/lib/python3*/site-packages/cmeel.prefix)"
[ -d /usr/include/eigen3 ] && [ -d /usr/include/urdf_model ] || { echo "needs headers: apt-get install libeigen3-dev liburdfdom-headers-dev" >&2; exit 1; }
bin="${TMPDIR:-/tmp}/spin-pinocchio-bench"
mjcf="${TMPDIR:-/tmp}/spin-pinocchio-bench.xml"
[ -x "$repo/.venv/bin/python" ] || { echo "run ./scripts/test once first (it creates .venv with MuJoCo)" >&2; exit 1; }
(cd "$repo" && .venv/bin/python - "$robot" "$mjcf") <<'PY'
import sys; from pathlib import Path
sys.path.insert(0, "tests")
import mujoco
from mujoco_model import mujoco_xml
m = mujoco.MjModel.from_xml_string(mujoco_xml(Path(sys.argv[1]).read_text()))
mujoco.mj_saveLastXML(sys.argv[2], m)
# Pinocchio's MJCF parser wants an inertial on every body; massless frames get a negligible one.
import xml.etree.ElementTree as ET
tree = ET.parse(sys.argv[2])
for body in tree.iter("body"):
    if body.find("inertial") is None:
        ET.SubElement(body, "inertial", pos="0 0 0", mass="1e-9", diaginertia="1e-12 1e-12 1e-12")
tree.write(sys.argv[2])
PY
if [ ! -x "$bin" ] || [ "$here/bench.cpp" -nt "$bin" ]; then
  g++ -std=c++17 -O3 -DNDEBUG -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 -DBOOST_FUSION_INVOKE_MAX_ARITY=12 -DBOOST_FUSION_INVOKE_FUNCTION_OBJECT_MAX_ARITY=12 -I"$prefix/include" -I/usr/include/eigen3 \
    "$here/bench.cpp" -o "$bin" -L"$prefix/lib" -Wl,-rpath,"$prefix/lib" \
    -lpinocchio_default -lpinocchio_parsers
fi
cargo build --release -q -p spin-cli --manifest-path "$repo/Cargo.toml"
spin="${CARGO_TARGET_DIR:-$repo/target}/release/spin-sa"
echo "== pinocchio"; "$bin" "$mjcf" "$samples"
echo "== spin";      "$spin" bench "$robot" --samples "$samples" --json
