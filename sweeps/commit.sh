# Sourced by the sweeps: commit_kept PATH MESSAGE commits PATH alone (a finished run's kept
# files), retrying while another finishing run holds git's index lock; 1 if it could not.
commit_kept() {
  for _ in 1 2 3 4 5; do
    git add -- "$1" && git commit -q -m "$2" -- "$1" && return
    sleep 2
  done
  echo "could not commit $1" >&2
  return 1
}
