# Source me: `source scripts/env.sh` puts this project's venv, colcon install and ROS wheel
# libraries on the paths (the logic lives in scripts/project_env.py, shared with Python).
_hrp2_dir="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"
eval "$(python3 "${_hrp2_dir}/project_env.py" --shell)"
unset _hrp2_dir
