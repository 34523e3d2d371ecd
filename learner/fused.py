"""Learner forwards with fewer, larger GEMMs over the unchanged `Networks` parameters (issue 13).

The discriminator runs once over [demo; agent; replay] rows instead of once per source, and the policy and
value MLPs share one observation normalization. Nothing here owns parameters: the weights are read from `Networks` at call time, so checkpoints, the
`PolicyState` an actor receives and `InferencePolicy` keep their layout. Each function is numerically the
separate forward it replaces, up to float32 rounding (tests/unit/test_learner_fused.py).
"""

from __future__ import annotations

import torch
from torch import nn

from learner.amp import disc_accuracy, disc_bce_loss, squared_weights
from physhsi import metric_keys
from physhsi.config import AMPConfig
from physhsi.models import Networks


def _relu_mlp(net: nn.Module) -> tuple[list[nn.Linear], nn.Linear]:
    """Returns (hidden Linear layers, output Linear) of an `mlp()` stack; raises TypeError otherwise.

    The fused code relies on the Linear/ReLU alternation `mlp()` builds (the hand-written input gradient
    below is only the autograd one for exactly that structure), so anything else is refused loudly.
    """
    layers = list(net.children())
    linears = [m for m in layers[0::2] if isinstance(m, nn.Linear)]
    relus = [m for m in layers[1::2] if type(m) is nn.ReLU]
    if len(layers) % 2 != 1 or len(linears) + len(relus) != len(layers):
        raise TypeError(f"expected an mlp() stack of Linear/ReLU, got {net}")
    return linears[:-1], linears[-1]


def policy_value(nets: Networks, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Returns (action mean [B, A], normalized value [B]) for raw observations obs [B, Do].

    Both MLPs read the same normalized obs, so it is normalized once. The two first layers are *not*
    one GEMM over concatenated [Hp + Hv, Do] weights: measured on the 2-core CPU VM (forward + backward,
    paper sizes) that was no faster at B = 1024 and 8-20 % slower at B = 8192, the split's backward
    copying a [B, Hp + Hv] gradient; a [2, H, H'] bmm for the second layers was no faster than two GEMMs
    either. Equals `nets.policy(obs)` and `nets.value_normalized(obs)`.
    """
    x = nets.policy.obs_norm.normalize(obs)
    return nets.policy.net(x), nets.value_net(x).squeeze(-1)


def disc_logits_and_input_grad(
    disc: nn.Module, x: torch.Tensor, n_grad: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Returns (logits [N], d logit_n / d x_n [n_grad, Da]) for normalized disc inputs x [N, Da].

    One forward over the whole concatenated batch (demo rows first, then agent and replay rows) instead
    of one per source. The input gradient of the first `n_grad` rows (the demo rows the gradient penalty
    is taken on) is computed by hand, W_1^T D_1 ... W_k^T D_k w_out with D_i the ReLU masks of those
    rows, which is what `autograd.grad(logits[:n_grad].sum(), x, create_graph=True)` computes, but
    without back-propagating zeros through the agent rows. It stays differentiable w.r.t. the weights
    (the masks are constants, as in autograd's double backward of ReLU), and x itself needs no grad.
    """
    hidden, out = _relu_mlp(disc)
    masks: list[torch.Tensor] = []
    h = x
    for layer in hidden:
        h = torch.relu(layer(h))
        masks.append(h[:n_grad] > 0)  # ReLU's derivative, as its backward takes it: output > 0
    logits = out(h).squeeze(-1)
    grad = out.weight.expand(n_grad, -1)  # d logit / d h_k [n_grad, H_k]: the logit layer is [1, H_k]
    for layer, mask in zip(reversed(hidden), reversed(masks), strict=True):
        grad = (grad * mask) @ layer.weight  # [n_grad, H_i] @ [H_i, H_(i-1)]
    return logits, grad


def disc_loss(
    nets: Networks, amp: AMPConfig, demo: torch.Tensor, agent: torch.Tensor
) -> tuple[torch.Tensor, dict[str, float]]:
    """Returns the discriminator loss (scalar) and its stats for raw demo rows [n, Da] vs agent rows [m, Da].

    BCE + disc_grad_penalty * E||dD/dx_demo||^2 + logit and weight regularizers (learner/amp.py), from one
    forward over the concatenated rows: normalization and the MLP act row by row and the two BCE terms are
    means over their own rows, so this equals one pass per source.
    """
    n = len(demo)
    x = nets.amp_norm.normalize(torch.cat([demo, agent]))
    logits, demo_grad = disc_logits_and_input_grad(nets.disc, x, n)
    demo_logits, agent_logits = logits[:n], logits[n:]
    bce = disc_bce_loss(demo_logits, agent_logits)
    gp = demo_grad.square().sum(-1).mean()  # = amp.gradient_penalty(demo_logits, demo input)
    logit_reg = squared_weights([nets.disc_logit_layer()])
    decay = squared_weights(nets.disc)
    total = bce + amp.disc_grad_penalty * gp + amp.disc_logit_reg * logit_reg + amp.disc_weight_decay * decay
    demo_acc, agent_acc = disc_accuracy(demo_logits.detach(), agent_logits.detach())
    return total, {
        metric_keys.DISC_LOSS: float(total.detach()),
        metric_keys.DISC_BCE: float(bce.detach()),
        metric_keys.DISC_GRAD_PENALTY: float(gp.detach()),
        metric_keys.DISC_DEMO_ACC: demo_acc,
        metric_keys.DISC_AGENT_ACC: agent_acc,
        metric_keys.DISC_DEMO_LOGIT: float(demo_logits.detach().mean()),
        metric_keys.DISC_AGENT_LOGIT: float(agent_logits.detach().mean()),
    }
