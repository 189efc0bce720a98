"""The ``README.md`` model card of a zoo run pushed to the Hugging Face Hub (``bepal_zoo.push_to_hub``)."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from bepal_envs import get_spec
from bepal_zoo.common.evaluation import METRIC_NAMES
from bepal_zoo.hub import EvalResult, ModelCardData
from bepal_zoo.plots import ALGO_LABELS
from bepal_zoo.presets import ALGOS


def read_text(path: str, missing: str) -> str:
    if not os.path.isfile(path):
        return missing
    with open(path, encoding="utf-8") as file:
        return file.read().strip()


def card_metadata(algo: str, env: str, metric: str, values: np.ndarray) -> str:
    """The card's YAML header: library, tags and a model-index entry with the score metric's mean +/- std."""
    result = EvalResult(
        task_type="reinforcement-learning",
        task_name="reinforcement-learning",
        dataset_type=env,
        dataset_name=env,
        metric_type=metric,
        metric_name=metric,
        metric_value=f"{values.mean():.2f} +/- {values.std():.2f}",
    )
    tags = ["reinforcement-learning", "multi-agent-reinforcement-learning", "bepal_zoo", algo, env]
    data = ModelCardData(library_name="bepal_zoo", tags=tags, model_name=algo, eval_results=[result])
    return data.to_yaml()


def metrics_table(results: dict[str, np.ndarray], metric: str, higher_is_better: bool) -> str:
    """Markdown table of every metric's mean ± std, the score metric first and in bold."""
    direction = "higher" if higher_is_better else "lower"
    score = results[metric]
    rows = [f"| **{metric}** (score, {direction} is better) | **{score.mean():.3f} ± {score.std():.3f}** |"]
    rows += [f"| {METRIC_NAMES.get(k, k)} | {v.mean():.3f} ± {v.std():.3f} |" for k, v in results.items() if k != metric]
    return "\n".join(["| metric | mean ± std |", "|---|---:|", *rows])


def model_card(repo: str, run: str, results: dict[str, np.ndarray], num_timesteps: int, options: dict[str, Any]) -> str:
    """The model card of ``run`` pushed to ``repo``.

    :param results: per-episode metrics of the final model (``evaluate_team_policy``)
    :param options: the ``push_to_hub`` arguments (``algo``, ``env``, ``organization``, ``repo_name``,
        ``n_episodes``, ``n_envs``, ``deterministic``, ``seed``)
    """
    algo, env = options["algo"], options["env"]
    spec = get_spec(env)
    metric, higher_is_better = spec.game.score
    label = ALGO_LABELS.get(algo, algo)
    policy = f"`{ALGOS[algo]['policy']}`" + (", with belief decoders in training" if ALGOS[algo]["aux"] else "")
    name = f" --repo-name {options['repo_name']}" if options.get("repo_name") else ""
    mode, seed = "greedy" if options["deterministic"] else "sampled", options["seed"]
    command = read_text(os.path.join(run, env, "command.txt"), "# (the run has no command.txt)")
    config = read_text(os.path.join(run, env, "config.yml"), "# (the run has no config.yml)")
    body = f"""
# **{label}** playing **{env}**

A team of communicating agents trained with the bepal_zoo preset `{algo}` ({policy}) on `{env}`
({spec.description}) for {num_timesteps:,} env-steps: the run `{os.path.basename(run)}`.

## Evaluation

The final model (`{env}.zip`) over {len(results[metric])} episodes on {options["n_envs"]} games ({mode} actions, seed {seed}):

{metrics_table(results, metric, higher_is_better)}

## Usage (with bepal_zoo)

```bash
python -m bepal_zoo.load_from_hub --algo {algo} --env {env} -orga {options["organization"]}{name} -f logs
python -m bepal_zoo.enjoy --algo {algo} --env {env} -f logs --no-render --n-episodes 64 --n-envs 64
```

From Python, with `huggingface_hub`:

```python
from huggingface_hub import hf_hub_download

from bepal_zoo import BEPAL

model = BEPAL.load(hf_hub_download("{repo}", "{env}.zip"))
```

## Training (with bepal_zoo)

```bash
{command}
python -m bepal_zoo.push_to_hub --algo {algo} --env {env} -f logs -orga {options["organization"]}{name}
```

Hyperparameters (`{env}/config.yml`):

```yaml
{config}
```

The files keep the zoo's run-folder layout: `{env}.zip` (final model), `best_model.zip` (best evaluation),
`evaluations.npz`, `progress.csv`, `{env}/config.yml`, `{env}/args.yml`, `{env}/command.txt`, where the run has them.
"""
    return f"---\n{card_metadata(algo, env, metric, results[metric])}\n---\n{body}"
