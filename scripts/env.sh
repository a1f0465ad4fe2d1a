# shellcheck shell=bash
# Source this file: `source scripts/env.sh`. It activates the project's virtual environment and the
# catkin workspace, so rosrun, rostest, rosmsg, rosbag and the project's Python packages work.
_rope_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ ! -x "$_rope_root/.venv/bin/python" ] || [ ! -f "$_rope_root/catkin_ws/devel/setup.bash" ]; then
  echo "scripts/env.sh: no .venv or catkin_ws/devel yet; run $_rope_root/scripts/setup first" >&2
  unset _rope_root
  # return when sourced, exit when run
  # shellcheck disable=SC2317
  return 1 2>/dev/null || exit 1
fi
# The ROS and venv scripts read unset variables: let them, also from a `set -u` script.
case $- in *u*) _rope_nounset=1; set +u ;; *) _rope_nounset=0 ;; esac
# Sourced without the caller's arguments: catkin's setup script hands its arguments to
# _setup_util.py, so a script's own --help would have printed that tool's usage instead.
_rope_source() {
  local file=$1
  set --
  # shellcheck disable=SC1090
  source "$file"
}
_rope_source "$_rope_root/.venv/bin/activate"
_rope_source "$_rope_root/catkin_ws/devel/setup.bash"
unset -f _rope_source
export ROPE_STACK_ROOT="$_rope_root"
export ROS_PYTHON_VERSION=3
[ "$_rope_nounset" -eq 0 ] || set -u
unset _rope_root _rope_nounset
