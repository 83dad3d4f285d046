# Sourced by the Catalyst tests. run_logged LOG CMD...: runs CMD with its output in LOG and sets rc. When the virtual X
# server that xvfb-run started could not be reached ("bad X server connection": an Xvfb start-up race on a loaded
# machine, seen in about one full-suite run in three, before the run did anything), the command runs once more and
# the test says so. Likewise when xvfb-run itself exits 5 because it could not remove its temporary directory after
# the run (its own cleanup, after caisson finished; seen in 2 of about 15 runs of catalyst_errors under load): the
# run's own exit code is lost then, so it runs once more. Any other failure counts at once.
run_logged() {
  local log=$1; shift
  "$@" > "$log" 2>&1
  rc=$?
  if [ $rc -eq 134 ] && grep -q 'bad X server connection' "$log"; then
    echo "note: the virtual X server could not be reached (Xvfb start-up race); running once more"
    "$@" > "$log" 2>&1
    rc=$?
  elif [ $rc -eq 5 ] && grep -q 'problem while cleaning up temporary directory' "$log"; then
    echo "note: xvfb-run could not clean up its temporary directory (the run's exit code is lost); running once more"
    "$@" > "$log" 2>&1
    rc=$?
  fi
}
