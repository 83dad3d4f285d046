# Sourced by the Catalyst tests. run_logged LOG CMD...: runs CMD with its output in LOG and sets rc. When the virtual X
# server that xvfb-run started could not be reached ("bad X server connection": an Xvfb start-up race on a loaded
# machine, seen in about one full-suite run in three, before the run did anything), the command runs once more and
# the test says so; any other failure counts at once.
run_logged() {
  local log=$1; shift
  "$@" > "$log" 2>&1
  rc=$?
  if [ $rc -eq 134 ] && grep -q 'bad X server connection' "$log"; then
    echo "note: the virtual X server could not be reached (Xvfb start-up race); running once more"
    "$@" > "$log" 2>&1
    rc=$?
  fi
}
