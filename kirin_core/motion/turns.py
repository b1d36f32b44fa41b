"""How far a prompt's turn goes, as an angle the sampler holds the motion to (numpy).

Why: a caption says *that* the animal turns ("trots and turns right"), and the network learned it as a yaw *rate*:
5 s of "turns right" came to 1–4 full revolutions, on our own test split too (a median 3.55× the clip's heading
change; MODEL_CARD.md, "Turns are still too many"). Like the flight clock (:mod:`kirin_core.motion.events`) for a
jump's timing, the turn's size is drawn from a text-conditioned prior fitted on the training captions
(:class:`TurnPrior`: the clip's net heading change in one of :data:`TURN_EDGES`' classes), and every sampling step's
x̂0 is projected onto that size of turn (:func:`turn_projection`), in the direction the network turns: its own
turning scaled to the drawn angle, what is missing spread evenly over the clip as one arc.

The prior reads the prompt's token features (:class:`TokenTurnPrior`): a mean of them, which the first prior
(:class:`TurnPrior`, a softmax regression, kept for models exported with it) read, cannot tell "turns its head to the
right" (a look: the clip goes straight) from "turns right" — it gave that look a 100 % turn, and a quarter of "turns
right" draws a U-turn — since the words are nearly the same and only their context differs, which each token's
contextual feature carries (MODEL_CARD, "Turn reader").
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, ClassVar

import numpy as np

from .features import SLICES
from ..errors import KirinError
from .text_prior import BandPrior, softmax

# Net heading change classes, degrees (+ = to the animal's left): circles right, about right, right, slightly right,
# straight, slightly left, left, about left, circles left — the bands the training captions word turns by
# (kirin_core.data.captions.measuring: straight under TURN_MIN_DEG, "veers" under SLIGHT_DEG, "turns" under UTURN_DEG,
# "turns around" under CIRCLE_DEG, "circles"), so a class is what a caption can tell apart; a test keeps them equal.
TURN_EDGES = (-300.0, -150.0, -60.0, -25.0, 25.0, 60.0, 150.0, 300.0)
TURN_CLASSES = len(TURN_EDGES) + 1
MAX_SCALE = 2.0            # the network's own turning is scaled by at most this much towards the drawn angle
MIN_OWN_TURN = np.radians(10.0)   # below this net turn the network's turning has no direction to scale


def turn_label(heading_deg: float | np.ndarray) -> np.ndarray:
    """The prior's class of a net heading change in degrees."""
    return TurnPrior.label(heading_deg)


@dataclass
class TurnPrior(BandPrior):
    """p(net heading change class | text): a softmax regression on the mean of a caption's token features, with the
    training clips' heading quartiles of each class (degrees) to draw the angle from (the first reader; a model
    exported with it keeps it, :class:`TokenTurnPrior` reads better)."""

    EDGES: ClassVar[tuple[float, ...]] = TURN_EDGES
    READS_TOKENS: ClassVar[bool] = False
    NAME: ClassVar[str] = "turn prior"
    SPAN: ClassVar[float] = 720.0

    def draw(self, pooled: np.ndarray | None, rng: np.random.Generator) -> float:
        """One variation's net heading change, radians: a class drawn from the prompt's probabilities, the angle
        uniform between that class's training quartiles."""
        return float(np.radians(self.draw_band(pooled, rng)[1]))

    @classmethod
    def from_dict(cls, d: dict):
        """The prior its settings describe: the token reader where they say so ("kind": "tokens"), else this one."""
        if isinstance(d, dict) and d.get("kind") == TokenTurnPrior.KIND:
            return TokenTurnPrior.from_dict(d)
        return super().from_dict(d)


# The reader's class probabilities are sharpened, p^(1/T), so that a prompt's turn is its likeliest size more often:
# our test split's turning captions drawn within 45° of their clip's heading 60.0 % at T = 1, 65.4 % at 0.5, 66.8 % at
# 0.3 (straight ones 97.3 / 97.8 / 97.8 %); 0.5 keeps some of a vague prompt's spread (MODEL_CARD "Turn reader").
READ_TEMPERATURE = 0.5


def gelu(x: np.ndarray) -> np.ndarray:
    """The tanh form of GELU (torch's ``approximate="tanh"``), so the numpy reader is the trained one."""
    return 0.5 * x * (1.0 + np.tanh(np.sqrt(2.0 / np.pi) * (x + 0.044715 * x ** 3)))


@dataclass
class TokenTurnPrior:
    """p(net heading change class | the prompt's token features): one GELU layer on each token feature, its max and
    mean over the tokens, a softmax layer; the training clips' heading quartiles of each class to draw from."""

    hidden_weight: np.ndarray    # (text_dim, H)
    hidden_bias: np.ndarray      # (H,)
    weight: np.ndarray           # (2H, classes)
    bias: np.ndarray             # (classes,)
    marginal: np.ndarray         # (classes,) training class frequencies
    quartiles: np.ndarray        # (classes, 3)
    temperature: float = READ_TEMPERATURE

    EDGES: ClassVar[tuple[float, ...]] = TURN_EDGES
    NAME: ClassVar[str] = "turn prior"
    KIND: ClassVar[str] = "tokens"
    READS_TOKENS: ClassVar[bool] = True

    def logits(self, tokens: np.ndarray) -> np.ndarray:
        """(..., classes) logits of (..., L, text_dim) token features (every token real)."""
        z = gelu(np.asarray(tokens, np.float64) @ self.hidden_weight + self.hidden_bias)
        return np.concatenate([z.max(-2), z.mean(-2)], -1) @ self.weight + self.bias

    def probabilities(self, tokens: np.ndarray | None, temperature: float | None = None) -> np.ndarray:
        """(classes,) class probabilities of one prompt's (L, text_dim) real token features (None: no text),
        sharpened by ``temperature`` (None: :attr:`temperature`; 1: the fitted ones)."""
        if tokens is None or len(tokens) == 0:
            return np.asarray(self.marginal, np.float64)
        t = self.temperature if temperature is None else float(temperature)
        return softmax(self.logits(tokens) / max(t, 1e-3))

    def turning(self, tokens: np.ndarray | None) -> float:
        """The fitted probability that the prompt turns by at least the captions' least turn (25°)."""
        p = self.probabilities(tokens, temperature=1.0)
        return float(1.0 - p[int(turn_label(0.0))])

    def draw(self, tokens: np.ndarray | None, rng: np.random.Generator) -> float:
        """One variation's net heading change, radians: a class drawn from the sharpened probabilities, the angle
        uniform between that class's training quartiles."""
        p = self.probabilities(tokens)
        c = int(rng.choice(len(p), p=p / p.sum()))
        lo, _, hi = self.quartiles[c]
        return float(np.radians(lo + (hi - lo) * float(rng.random())))

    @classmethod
    def fit(cls, tokens: list[np.ndarray], headings: np.ndarray, hidden: int = 64, epochs: int = 8,
            seed: int = 0, progress=None) -> "TokenTurnPrior":
        """Fit on each caption's (L, text_dim) token features and its clip's net heading change (degrees): AdamW,
        lr 2e-3, weight decay 1e-2, batches of 256 (torch, training time only; seeded)."""
        import torch
        h = np.asarray(headings, np.float64)
        if len(tokens) != len(h) or not len(h) or not np.all(np.isfinite(h)):
            raise KirinError("The turn prior needs one finite heading per caption.")
        y = turn_label(h)
        n, dim = len(tokens), int(tokens[0].shape[-1])
        longest = max(len(t) for t in tokens)
        x = np.zeros((n, longest, dim), np.float32)
        m = np.zeros((n, longest), np.float32)
        for i, t in enumerate(tokens):
            x[i, :len(t)], m[i, :len(t)] = t, 1.0
        gen = torch.Generator().manual_seed(int(seed))
        torch.manual_seed(int(seed))
        hid, out = torch.nn.Linear(dim, hidden), torch.nn.Linear(2 * hidden, TURN_CLASSES)
        params = list(hid.parameters()) + list(out.parameters())
        opt = torch.optim.AdamW(params, lr=2e-3, weight_decay=1e-2)
        X, M, Y = torch.from_numpy(x), torch.from_numpy(m), torch.from_numpy(np.asarray(y, np.int64))

        def forward(xb, mb):
            z = torch.nn.functional.gelu(hid(xb), approximate="tanh")
            top = (z + (mb[..., None] - 1.0) * 1e4).max(1).values
            mean = (z * mb[..., None]).sum(1) / mb.sum(1, keepdim=True)
            return out(torch.cat([top, mean], -1))

        for ep in range(int(epochs)):
            for j in torch.randperm(n, generator=gen).split(256):
                loss = torch.nn.functional.cross_entropy(forward(X[j], M[j]), Y[j])
                opt.zero_grad()
                loss.backward()
                opt.step()
            if progress is not None:
                progress(ep + 1, int(epochs), float(loss))
        q = np.empty((TURN_CLASSES, 3))
        bounds = np.r_[-720.0, TURN_EDGES, 720.0]
        for c in range(TURN_CLASSES):
            hc = h[y == c]
            q[c] = np.percentile(hc, [25, 50, 75]) if len(hc) else np.full(3, 0.5 * (bounds[c] + bounds[c + 1]))
        g = lambda t: t.detach().numpy().astype(np.float64)  # noqa: E731
        return cls(hidden_weight=g(hid.weight).T, hidden_bias=g(hid.bias), weight=g(out.weight).T,
                   bias=g(out.bias), marginal=np.bincount(y, minlength=TURN_CLASSES) / len(y), quartiles=q)

    def to_dict(self) -> dict:
        return {"kind": self.KIND, "hidden_weight": np.asarray(self.hidden_weight).tolist(),
                "hidden_bias": np.asarray(self.hidden_bias).tolist(), "weight": np.asarray(self.weight).tolist(),
                "bias": np.asarray(self.bias).tolist(), "marginal": np.asarray(self.marginal).tolist(),
                "quartiles": np.asarray(self.quartiles).tolist(), "temperature": float(self.temperature),
                "edges": list(self.EDGES)}

    @classmethod
    def from_dict(cls, d: dict) -> "TokenTurnPrior":
        try:
            hw, hb, w, b, m, q = (np.asarray(d[k], np.float64) for k in
                                  ("hidden_weight", "hidden_bias", "weight", "bias", "marginal", "quartiles"))
            edges, t = tuple(float(e) for e in d["edges"]), float(d.get("temperature", READ_TEMPERATURE))
        except (KeyError, TypeError, ValueError):
            raise KirinError(f"The {cls.NAME}'s settings are incomplete.") from None
        n = TURN_CLASSES
        if edges != tuple(cls.EDGES) or hw.ndim != 2 or hb.shape != (hw.shape[1],) or \
                w.shape != (2 * hw.shape[1], n) or b.shape != (n,) or m.shape != (n,) or q.shape != (n, 3) or \
                not all(np.all(np.isfinite(a)) for a in (hw, hb, w, b, q)) or not t > 0:
            raise KirinError(f"The {cls.NAME}'s settings do not match this Kirin's.")
        return cls(hidden_weight=hw, hidden_bias=hb, weight=w, bias=b, marginal=m, quartiles=q, temperature=t)


def turn_projection(targets: np.ndarray, fps: float,
                    free: np.ndarray | None = None) -> Callable[[np.ndarray], np.ndarray]:
    """A projection of (K, T, D) denormalised features onto K net heading changes (radians, over the frames the
    decoder integrates, 0…T−2). The size is the drawn one; the direction is the network's own where it turns by at
    least :data:`MIN_OWN_TURN` (it reads left and right from the prompt's words far better than the prior's linear
    fit: the previous shipped model's held-out turns went the asked way in 54 of 57 samples, while turning far too
    much), the drawn one otherwise. The network's turning is then scaled (by at most :data:`MAX_SCALE`) to that
    angle, keeping when and how sharply it turns; a smaller sway is kept with its net turn replaced. What scaling
    leaves is one constant yaw rate over the clip (an even arc).

    ``free`` ((K, T) or (T,) bool; None: every frame) limits all of this to the frames whose yaw is the sample's
    own — a sequence window's frames after the held tail of the window before it: the net turn, the scaling and the
    even arc are over those frames, and the held ones are left as they are."""
    a = np.abs(np.asarray(targets, np.float64).reshape(-1))
    drawn_sign = np.where(np.asarray(targets, np.float64).reshape(-1) < 0, -1.0, 1.0)
    yv = SLICES["root_yaw_velocity"].start
    dt = 1.0 / float(fps)

    def project(feats: np.ndarray) -> np.ndarray:
        f = np.array(feats, dtype=np.float64, copy=True)
        n = f.shape[-2] - 1
        if n < 1:
            return f
        fm = (np.ones(f.shape[:-2] + (n,)) if free is None else
              np.broadcast_to(np.asarray(free, bool)[..., :n], f.shape[:-2] + (n,)).astype(np.float64))
        count = fm.sum(-1)
        w = f[..., :n, yv]                                   # (K, n) rad/s
        own = (w * fm).sum(-1) * dt
        turns = np.abs(own) >= MIN_OWN_TURN
        target = np.where(turns, np.sign(own), drawn_sign) * a
        scale = np.clip(target / np.where(turns, own, 1.0), 0.0, MAX_SCALE)
        mean = (w * fm).sum(-1) / np.maximum(count, 1.0)
        projected = np.where(turns[:, None], w * scale[:, None], w - mean[:, None])
        projected = projected + ((target - (projected * fm).sum(-1) * dt) / (np.maximum(count, 1.0) * dt))[:, None]
        f[..., :n, yv] = np.where(fm > 0, projected, w)
        return f
    return project


__all__ = ["MAX_SCALE", "MIN_OWN_TURN", "READ_TEMPERATURE", "TURN_CLASSES", "TURN_EDGES", "TokenTurnPrior", "TurnPrior",
           "gelu", "turn_label", "turn_projection"]
