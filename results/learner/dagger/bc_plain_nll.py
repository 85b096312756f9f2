"""Comparison run: behaviour cloning with the PPO loss used before per-dimension action normalization.

    python results/learner/dagger/bc_plain_nll.py train --algo ppo ... --bc-demos 10 ...   (spacecapture train's flags)

Replaces ``agents.bc.pretrain`` by the earlier PPO loss (the negative log-likelihood of the expert action under
the diagonal Gaussian, targets clipped to ±0.999, no per-dimension weighting) and turns off the output
rescaling (``agents.bc.scale_actor_output``), then runs ``spacecapture`` with the given arguments.  PPO only.
"""

import sys

import numpy as np

import agents.bc as bc


def plain_nll_pretrain(model, obs, actions, epochs=10, batch_size=256, lr=1e-3, normalize_actions=True):
    import torch as th

    policy = model.policy
    params = [p for name, p in policy.named_parameters() if "value_net" not in name]
    optimizer = th.optim.Adam(params, lr=lr)
    obs_t = th.as_tensor(np.asarray(obs, dtype=np.float32))
    act_t = th.as_tensor(np.clip(np.asarray(actions, dtype=np.float32), -bc.PPO_TARGET_CLIP, bc.PPO_TARGET_CLIP))
    generator = th.Generator().manual_seed(int(model.seed or 0))
    losses = []
    policy.set_training_mode(True)
    for _ in range(epochs):
        order = th.randperm(len(obs_t), generator=generator)
        total = 0.0
        for start in range(0, len(obs_t), batch_size):
            idx = order[start : start + batch_size]
            _, log_prob, _ = policy.evaluate_actions(obs_t[idx], act_t[idx])
            loss = -log_prob.mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / len(obs_t))
    policy.set_training_mode(False)
    return losses


bc.pretrain = plain_nll_pretrain
bc.scale_actor_output = lambda model, actions: None

from agents.cli import main  # noqa: E402

sys.exit(main(sys.argv[1:]))
