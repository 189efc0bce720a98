#!/bin/bash
# 4 fresh GRF runs with the progress reward, from a frozen snapshot of the code
cd /work/runs/s6
export PYTHONPATH=/work/runs/s6/snap:/work/runs/s6/snap/envs
for algo in bepal tarmac; do for seed in 1 2; do
  nohup python -m bepal_zoo.train --algo $algo --env grf-3v1 -n 2000000 --seed $seed --eval-freq 25000 \
    --eval-episodes 48 --save-freq 25000 --num-threads 1 --verbose 0 -f /work/runs/s6/grf_progress \
    --hyperparams n_envs:16 batch_size:8 "env_kwargs:{n_workers: 1, rewards: 'scoring,progress'}" \
    > /work/runs/s6/grf_progress_${algo}_${seed}.log 2>&1 &
done; done
