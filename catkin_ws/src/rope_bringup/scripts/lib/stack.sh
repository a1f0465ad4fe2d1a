# shellcheck shell=bash
# Start-up helpers for scripts that run the stack without roslaunch. Source after scripts/env.sh:
#
#   source "$(rospack find rope_bringup)/scripts/lib/stack.sh"
#   stack_init "$run_dir"                 # logs/ and pids in run_dir; stops everything on exit
#   stack_start_master                    # unless one already answers at ROS_MASTER_URI
#   stack_start_node sim panda_bullet_sim sim_node _rate_hz:=30   # refused if /sim is running
#   stack_wait_topic /camera/image_raw 30
#   stack_wait_service /sim/reset 30
#   stack_idle                            # until Ctrl-C; then every started process is stopped
#
# Each process runs in a session of its own (so a Ctrl-C reaches only this script, which then
# stops the processes in reverse start order: SIGINT, then SIGTERM, then SIGKILL to the group).

STACK_LIB_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"  # beside ros_wait.py
STACK_RUN_DIR=""
STACK_PGIDS=()
STACK_NAMES=()
STACK_STOPPED=0

stack_log() { printf '[stack %s] %s\n' "$(date +%H:%M:%S)" "$*" >&2; }

# stack_init RUN_DIR: make RUN_DIR/logs, reset RUN_DIR/pids, and stop everything on exit.
stack_init() {
  STACK_RUN_DIR="${1:?stack_init needs a run folder}"
  mkdir -p "$STACK_RUN_DIR/logs"
  : > "$STACK_RUN_DIR/pids"
  STACK_PGIDS=()
  STACK_NAMES=()
  STACK_STOPPED=0
  trap 'stack_stop_all' EXIT
  trap 'stack_log "interrupted"; exit 130' INT
  trap 'stack_log "terminated"; exit 143' TERM
}

# stack_spawn NAME COMMAND...: run COMMAND in a new session, output to logs/NAME.log.
stack_spawn() {
  local name="$1"
  shift
  [ -n "$STACK_RUN_DIR" ] || { stack_log "stack_init was not called"; return 1; }
  local log="$STACK_RUN_DIR/logs/$name.log" pidfile="$STACK_RUN_DIR/logs/.$name.pid"
  rm -f "$pidfile"
  # bash -c records its own pid, which is the new session's (and process group's) id; the single
  # quotes are meant: $$ and "$@" are the inner shell's.
  # shellcheck disable=SC2016
  setsid bash -c 'echo $$ > "$0"; exec "$@"' "$pidfile" "$@" > "$log" 2>&1 < /dev/null &
  local waited=0
  while [ ! -s "$pidfile" ] && [ "$waited" -lt 50 ]; do sleep 0.1; waited=$((waited + 1)); done
  [ -s "$pidfile" ] || { stack_log "could not start $name ($*)"; return 1; }
  local pgid
  pgid="$(cat "$pidfile")"
  rm -f "$pidfile"
  STACK_PGIDS+=("$pgid")
  STACK_NAMES+=("$name")
  echo "$pgid $name" >> "$STACK_RUN_DIR/pids"
  sleep 0.3
  if ! kill -0 "$pgid" 2>/dev/null; then
    stack_log "$name exited at once; the end of $log:"
    tail -n 20 "$log" >&2
    return 1
  fi
  stack_log "started $name (pid $pgid, log $log)"
}

# stack_start_master [TIMEOUT_S]: start roscore at ROS_MASTER_URI's port unless a master answers.
stack_start_master() {
  local timeout="${1:-20}"
  if python "$STACK_LIB_DIR/ros_wait.py" master --timeout 0 2>/dev/null; then
    stack_log "using the running master at ${ROS_MASTER_URI:-http://localhost:11311}"
    return 0
  fi
  local port="${ROS_MASTER_URI:-http://localhost:11311}"
  port="${port##*:}"
  port="${port%%/*}"
  stack_spawn roscore roscore -p "$port" || return 1
  if ! python "$STACK_LIB_DIR/ros_wait.py" master --timeout "$timeout"; then
    stack_log "the master did not come up; see $STACK_RUN_DIR/logs/roscore.log"
    return 1
  fi
}

# stack_start_node NAME PACKAGE EXECUTABLE [ARGS...]: rosrun it as node NAME (logs/NAME.log).
stack_start_node() {
  local name="$1" package="$2" executable="$3"
  shift 3
  # A second node of the same name would make the master shut the running one down (another
  # stack's, or a user's): refuse instead.
  if python "$STACK_LIB_DIR/ros_wait.py" node "/$name" --timeout 0 2>/dev/null; then
    stack_log "a node /$name is already running at ${ROS_MASTER_URI:-http://localhost:11311}" \
      "(another stack?); stop it or use another ROS_MASTER_URI"
    return 1
  fi
  stack_spawn "$name" rosrun "$package" "$executable" "__name:=$name" "$@"
}

# _stack_wait KIND NAME TIMEOUT_S: ros_wait.py for KIND NAME, giving up early when the process
# started last (the one that should bring it up) has exited; then the end of its log is shown.
_stack_wait() {
  local kind="$1" name="$2" timeout="$3" watch=()
  local last=$((${#STACK_PGIDS[@]} - 1))
  if [ "$last" -ge 0 ]; then watch=(--while-alive "${STACK_PGIDS[$last]}"); fi
  python "$STACK_LIB_DIR/ros_wait.py" "$kind" "$name" --timeout "$timeout" "${watch[@]}" && return 0
  if [ "$last" -ge 0 ] && ! _stack_group_alive "${STACK_PGIDS[$last]}"; then
    local log="$STACK_RUN_DIR/logs/${STACK_NAMES[$last]}.log"
    stack_log "${STACK_NAMES[$last]} exited; the end of $log:"
    tail -n 20 "$log" >&2
  fi
  return 1
}

# stack_wait_topic TOPIC [TIMEOUT_S]: until a publisher of TOPIC is registered.
stack_wait_topic() {
  _stack_wait topic "$1" "${2:-20}" || {
    stack_log "no publisher of $1; node logs are in $STACK_RUN_DIR/logs"
    return 1
  }
}

# stack_wait_service SERVICE [TIMEOUT_S]: until SERVICE is registered.
stack_wait_service() {
  _stack_wait service "$1" "${2:-20}" || {
    stack_log "no service $1; node logs are in $STACK_RUN_DIR/logs"
    return 1
  }
}

# stack_idle: wait until interrupted, or until one of the started processes exits.
stack_idle() {
  while :; do
    local i
    for i in "${!STACK_PGIDS[@]}"; do
      if ! kill -0 "${STACK_PGIDS[$i]}" 2>/dev/null; then
        stack_log "${STACK_NAMES[$i]} exited; see $STACK_RUN_DIR/logs/${STACK_NAMES[$i]}.log"
        return 1
      fi
    done
    sleep 1 &
    wait $!
  done
}

_stack_group_alive() { kill -0 -- "-$1" 2>/dev/null; }

# stack_stop_all: stop every started process group, last started first.
stack_stop_all() {
  [ "$STACK_STOPPED" -eq 0 ] || return 0
  STACK_STOPPED=1
  local i pgid signal tries
  for ((i = ${#STACK_PGIDS[@]} - 1; i >= 0; i--)); do
    pgid="${STACK_PGIDS[$i]}"
    _stack_group_alive "$pgid" || continue
    for signal in INT TERM KILL; do
      kill "-$signal" -- "-$pgid" 2>/dev/null
      tries=0
      while _stack_group_alive "$pgid" && [ "$tries" -lt 50 ]; do sleep 0.1; tries=$((tries + 1)); done
      _stack_group_alive "$pgid" || break
    done
    stack_log "stopped ${STACK_NAMES[$i]} (last signal: $signal)"
  done
}
