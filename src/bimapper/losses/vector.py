"""HDMapNet's instance and direction losses for the vector heads (docs/MODEL.md, "Vector maps").

* :func:`discriminative_loss` (De Brabandere et al. 2017, as HDMapNet trains its embedding): per
  sample and class, with ``mu_k`` the mean embedding of instance k's cells,
  ``var = mean_k mean_{i in k} max(|e_i - mu_k| - delta_v, 0)^2``,
  ``dist = mean_{k != l} max(2 delta_d - |mu_k - mu_l|, 0)^2`` (instances of the same class; none
  with one instance), ``reg = mean_k |mu_k|``; each summed over classes and averaged over the batch.
* :func:`direction_loss`: the target puts 1/2 on a cell's forward bin and 1/2 on the reverse bin
  (a map line has no direction a camera can see; HDMapNet's two-hot target), binary cross-entropy
  between the softmax over the D + 1 channels and that target, averaged over the cells on a line
  and all channels.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

__all__ = ["direction_loss", "direction_target", "discriminative_loss"]


def discriminative_loss(
    embedding: torch.Tensor,
    instance: torch.Tensor,
    class_index: torch.Tensor,
    classes: tuple[int, ...],
    delta_v: float,
    delta_d: float,
) -> dict[str, torch.Tensor]:
    """``var``, ``dist`` and ``reg`` terms (module docstring) of ``embedding (B, E, Y, X)`` for the
    instance ids ``instance (B, Y, X)`` (0 none) of the class map ``class_index (B, Y, X)``; only the
    class channels in ``classes`` count."""
    b, e = embedding.shape[:2]
    assert instance.shape == (b, *embedding.shape[2:]) == class_index.shape, "discriminative_loss: shapes"
    zero = embedding.sum() * 0.0  # keeps the graph (and the dtype) when nothing is on the map
    var, dist, reg = zero, zero, zero
    flat = embedding.flatten(2)  # (B, E, P)
    for s in range(b):
        ids_s, cls_s = instance[s].flatten(), class_index[s].flatten()
        for c in classes:
            cells = torch.nonzero((cls_s == c) & (ids_s > 0)).squeeze(1)
            if cells.numel() == 0:
                continue
            ids, inverse = torch.unique(ids_s[cells], return_inverse=True)
            k = ids.numel()
            f = flat[s][:, cells].T  # (P_c, E)
            count = torch.zeros(k, device=f.device, dtype=f.dtype).index_add_(0, inverse, torch.ones_like(f[:, 0]))
            mu = torch.zeros(k, e, device=f.device, dtype=f.dtype).index_add_(0, inverse, f) / count[:, None]
            pull = F.relu(torch.linalg.norm(f - mu[inverse], dim=1) - delta_v) ** 2
            var = var + (torch.zeros_like(count).index_add_(0, inverse, pull) / count).mean()
            if k > 1:
                gap = torch.linalg.norm(mu[:, None] - mu[None], dim=2)  # (k, k)
                off = ~torch.eye(k, dtype=torch.bool, device=f.device)
                dist = dist + (F.relu(2 * delta_d - gap[off]) ** 2).mean()
            reg = reg + torch.linalg.norm(mu, dim=1).mean()
    return {"var": var / b, "dist": dist / b, "reg": reg / b}


def direction_target(direction: torch.Tensor, bins: int) -> torch.Tensor:
    """Two-hot targets ``(B, D + 1, Y, X)`` of forward bins ``direction (B, Y, X)`` (0 = no line: all
    mass on channel 0; else 1/2 on the bin and 1/2 on the bin half a turn away)."""
    d = direction.long()
    on = d > 0
    back = torch.where(on, (d - 1 + bins // 2) % bins + 1, torch.zeros_like(d))
    target = F.one_hot(d, bins + 1).float() + F.one_hot(back, bins + 1).float()
    return (target / target.sum(-1, keepdim=True)).permute(0, 3, 1, 2)


def direction_loss(logits: torch.Tensor, direction: torch.Tensor) -> torch.Tensor:
    """Module docstring: ``logits (B, D + 1, Y, X)``, forward bins ``direction (B, Y, X)`` uint8."""
    bins = logits.shape[1] - 1
    target = direction_target(direction, bins).to(logits.dtype)
    probs = torch.softmax(logits.float(), dim=1).clamp(1e-7, 1 - 1e-7)
    per = F.binary_cross_entropy(probs, target.float(), reduction="none")  # (B, D + 1, Y, X)
    on = (direction > 0).unsqueeze(1).to(per.dtype)
    return (per * on).sum() / (on.sum() * per.shape[1]).clamp_min(1)
