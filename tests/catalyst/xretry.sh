# Sourced by the Catalyst tests. run_logged LOG CMD...: runs CMD with its output in LOG and sets rc.
# The virtual X server is the one flaky part of these tests on a loaded 2-core machine, so two failures of it are
# retried (up to five attempts, 3, 10, 20 and 30 s apart), and the test says so; any other failure counts at once:
#  - "bad X server connection" (exit 134): VTK could not reach the Xvfb that xvfb-run had started (seen in about
#    one full-suite run in three, and once in three consecutive tests while the machine was at a load of 6-10);
#  - xvfb-run exiting 5 because it could not remove its temporary directory after the run (its own cleanup, after
#    caisson finished; the run's exit code is lost then; 2 of about 15 runs of catalyst_errors under load).
#  - a 2-rank run that hangs in ParaView's image capture of the initial state (both ranks in
#    vtkSMViewProxy::CaptureWindow, after "New time step is not after last time step"; seen in about one full-suite
#    run in ten in session 13, never in 36 runs of the same command alone or beside other loads): the callers that
#    render on 2 ranks give each run a time limit (timeout -s TERM, exit 124: Loguru then prints the ranks' stacks
#    into the log, which is kept), and only a hang whose stack shows the capture is retried. The one kept so far
#    (session 13) is a collective mismatch inside ParaView: rank 0 in vtkMPIMoveData::DataServerGatherToZero
#    (MPI_Gather), rank 1 in vtkSynchronizedRenderers::SlaveStartRender (MPI_Bcast);
# On a fresh machine (session 9) the X connection failed for about two minutes on end, seven attempts of
# catalyst_mpi_pieces in a row (rank 1 each time), and then passed again without any change: hence the longer pauses.
run_logged() {
  local log=$1; shift
  local attempt pause
  for attempt in 1 2 3 4 5; do
    "$@" > "$log" 2>&1
    rc=$?
    if [ $rc -eq 134 ] && grep -q 'bad X server connection' "$log"; then
      echo "note: attempt $attempt: the virtual X server could not be reached"
    elif [ $rc -eq 124 ] && grep -q 'Signal: SIGTERM' "$log" && grep -q 'vtkSMViewProxy::CaptureWindow' "$log"; then
      cp "$log" "$log.hung$attempt"
      echo "note: attempt $attempt: the run hung in ParaView's image capture (vtkSMViewProxy::CaptureWindow) and was" \
           "stopped by its time limit; its log with the ranks' stacks: $log.hung$attempt"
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
