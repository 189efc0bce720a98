#!/bin/bash
# The speed benchmark, the code before the sparse path (OLD, e.g. a worktree of c4893d4) against this checkout
# (NEW), one after the other, with every training process of the machine paused meanwhile.
#   OLD=/path/to/old/checkout bash docs/results/tj-sparse-speed/speed_old_new.sh   (from the repository root)
OLD=$(realpath "${OLD:?set OLD to a checkout of the code before the change}"); NEW=$(realpath "${NEW:-.}")
pkill -STOP -f "m bepal_zoo.train"
trap 'pkill -CONT -f "m bepal_zoo.train"' EXIT
for E in 4 1; do
  for C in $OLD $NEW; do
    echo "== $C tj-hard n_epochs=$E"; cd $C && PYTHONPATH=$C:$C/envs python -m bepal_zoo.speed --envs tj-hard --n-envs 128 --iterations 2 --n-epochs $E --repeats 2 --num-threads 2 2>&1 | tail -4
  done
done
for E in 1 4; do
  for C in $OLD $NEW; do
    echo "== $C tj-hard-add0.1 pp-obstacles n_epochs=$E"; cd $C && PYTHONPATH=$C:$C/envs python -m bepal_zoo.speed --envs tj-hard-add0.1 pp-obstacles --n-envs 128 --iterations 2 --n-epochs $E --num-threads 2 2>&1 | tail -5
  done
done
