# Sourced by the benchmark scripts. `at_commit SHA ARGS` runs `python ARGS` under the code of an
# earlier commit, for the commands whose flags measured no gain and were removed since: that
# commit's package (a worktree under runs/, made once) is imported before this one, as python -P
# leaves the current folder off the path. Paths on the command line stay this tree's.
at_commit() {
  local sha=$1
  shift
  [ -d runs/at-$sha ] || git worktree add --detach runs/at-$sha $sha > /dev/null
  PYTHONPATH=runs/at-$sha python -P "$@"
}
