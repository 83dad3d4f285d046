# Sourced by the Catalyst tests. xvfb_run CMD...: CMD under a virtual X server of its own. run_logged LOG CMD...: runs
# CMD with its output in LOG and sets rc.
#
# The virtual X server runs with -noreset (catalyst/adaptor.hpp's kXvfbServerArgs, which caisson's own xvfb-run
# uses). Without it an X server resets when its last client disconnects and refuses connections while it does. On 2
# ranks that was the cause of both failures these tests used to retry (session 17, a 2-core machine, the 2-rank
# call of catalyst_mpi_pieces: without -noreset 22 of 50 runs passed, 26 aborted with "bad X server connection",
# 2 hung; with it 80 of 80 passed; docs/VALIDATION.md):
#  - "bad X server connection" (exit 134): a rank's window connected during a reset;
#  - a 2-rank run that hangs in ParaView's image capture of the initial state: one rank gathers its geometry to
#    rank 0 (vtkMPIMoveData gather-to-0, as when remote rendering is unavailable: presumably its check of the
#    display fell into a reset) while rank 0 composites (IceT). Its log shows no stack at times (CI, session 16's last run).
# They are still retried (a note says so), as is xvfb-run exiting 5 when it cannot remove its temporary directory
# after the run (its own cleanup, after caisson finished; the run's exit code is lost then; 2 of about 15 runs of
# catalyst_errors under load). Up to five attempts, 3, 10, 20 and 30 s apart; any other failure counts at once.
# The callers that render on 2 ranks give each run a time limit (timeout -s TERM, exit 124), and any run that
# reaches it is retried with its log kept: a run that hangs every time still fails, after five limits.
XVFB_SERVER_ARGS="-ac -noreset -screen 0 1280x1024x24"
xvfb_run() { xvfb-run -a -n $((100 + RANDOM % 20000)) -s "$XVFB_SERVER_ARGS" "$@"; }
run_logged() {
  local log=$1; shift
  local attempt pause
  for attempt in 1 2 3 4 5; do
    "$@" > "$log" 2>&1
    rc=$?
    if [ $rc -eq 134 ] && grep -q 'bad X server connection' "$log"; then
      echo "note: attempt $attempt: the virtual X server could not be reached"
    elif [ $rc -eq 124 ]; then
      cp "$log" "$log.hung$attempt"
      echo "note: attempt $attempt: the run reached its time limit (a hang$(grep -q 'vtkSMViewProxy::CaptureWindow' "$log" \
           && echo " in ParaView's image capture")); its log: $log.hung$attempt"
    elif [ $rc -eq 5 ] && grep -q 'problem while cleaning up temporary directory' "$log"; then
      echo "note: attempt $attempt: xvfb-run could not clean up its temporary directory (the run's exit code is lost)"
    else
      return 0
    fi
    [ $attempt -lt 5 ] || break
    case $attempt in 1) pause=3 ;; 2) pause=10 ;; 3) pause=20 ;; *) pause=30 ;; esac
    echo "      running once more in $pause s"
    sleep $pause
  done
}
