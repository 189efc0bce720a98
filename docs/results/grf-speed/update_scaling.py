"""One PPO update's wall time on grf-3v1 against the games per minibatch: is it bound by the sequential steps?

    python docs/results/grf-speed/update_scaling.py   (one torch thread; gfootball installed)

The `speed` command's TarMAC model with every belief decoder, 16 games of 80 steps, 4 epochs; the median of three
updates of the same rollout per minibatch size.
"""

import time

from bepal_zoo.common.threads import set_num_threads
from bepal_zoo.speed import make_model

set_num_threads(1)
for batch in (4, 8, 16):
    model = make_model("grf-3v1", 16, 64, 8, "tarmac", n_epochs=4, n_steps=80, batch_size=batch, env_kwargs={"n_workers": 1})
    model.learn(model.n_steps * model.n_envs)  # one rollout in the buffer
    times = []
    for _ in range(3):
        start = time.perf_counter()
        model.train()
        times.append(time.perf_counter() - start)
    passes, seconds = 4 * (16 // batch), sorted(times)[1]
    print(
        f"minibatch {batch:2d} games: {passes} passes of 80 steps, update {seconds:.2f} s, "
        f"{seconds / passes / 80 * 1e3:.2f} ms per sequential step",
        flush=True,
    )
    model.get_env().close()  # type: ignore[union-attr]
