"""Bag of local depth features: rotation-invariant local shape descriptors of many depth views,
quantised with a visual vocabulary learnt on the collection, one word histogram per model.

The approach of Ohbuchi, Osada, Furuya, Banno, "Salient local visual features for shape-based
3D model retrieval" (SMI 2008; "BF-SIFT") and Furuya & Ohbuchi, "Dense sampling and fast
encoding for 3D model retrieval using bag-of-visual features" (CIVR 2009; "BF-DSIFT"): local
features of depth images from views all around the model, pooled into one histogram of visual
words, so that the descriptor depends on which local shapes a model has and not on how its
parts are posed — what articulated classes (humans, hands, octopi in different poses) need.

How this differs from those papers: the local feature is not SIFT but a ring descriptor of the
depth surface, invariant to rotation in the image plane by construction: around each sample
point (a grid over the silhouette), for three rings, the histogram of the surface's shape index
(Koenderink & van Doorn 1992, from the curvatures of the depth map as a height field, weighted
by curvedness), the fraction of the ring covered by the model and the mean depth relative to the
centre (divided by the ring's radius); the vocabulary is learnt by k-means (k-means++ seeding,
fixed seed) on a sample of the collection's own features — no labels, nothing downloaded — and
histograms are compared with the Jensen–Shannon divergence instead of the KL divergence.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Sequence

import numpy as np

from ..views import height_maps

SI_BINS = 8
# Pixel radii at 64 px, scaled with the size. Wider rings (out to 9, 13 or 15 px) scored no
# better on the SHREC'07 subset and cost twice the time.
RINGS = ((0.0, 2.0), (2.0, 4.0), (4.0, 7.0))


def fibonacci_directions(n: int) -> np.ndarray:
    """(n, 3) unit vectors spread evenly over the sphere (a Fibonacci lattice)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = np.pi * (3.0 - 5.0 ** 0.5) * i
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


@lru_cache(maxsize=None)
def _ring_offsets(size: int):
    """Pixel offsets (O, 2) within the outer ring, the ring one-hot (O, rings), each ring's
    pixel count and outer radius, at this image size."""
    scale = size / 64.0
    reach = int(np.ceil(RINGS[-1][1] * scale))
    dy, dx = np.mgrid[-reach:reach + 1, -reach:reach + 1]
    r = np.hypot(dy, dx).ravel()
    onehot = np.stack([(r >= lo * scale) & (r < hi * scale) for lo, hi in RINGS], axis=1)
    inside = onehot.any(axis=1)
    onehot = onehot[inside].astype(np.float64)
    offs = np.stack([dy.ravel()[inside], dx.ravel()[inside]], axis=1)
    return offs, onehot, onehot.sum(axis=0), np.array([hi * scale for _, hi in RINGS]), reach


@lru_cache(maxsize=None)
def _disc_runs(size: int):
    """Per ring's outer disc (``r < hi``), the flat offsets into row-wise prefix sums (rows of
    ``side + 1`` entries, ``side = size + 2 reach``) whose differences add up to the disc's sum:
    ``(lo, hi)`` index arrays, one entry per row of the disc. The ring pixels of
    :func:`_ring_offsets` are differences of consecutive discs."""
    offs, onehot, _, _, reach = _ring_offsets(size)
    side = size + 2 * reach
    runs = []
    for r in range(onehot.shape[1]):
        inside = onehot[:, :r + 1].any(axis=1)
        lo, hi = [], []
        for dy in np.unique(offs[inside, 0]):
            dx = offs[inside & (offs[:, 0] == dy), 1]
            w = dx.max()
            assert dx.min() == -w and len(dx) == 2 * w + 1  # a disc row is one run
            lo.append(dy * (side + 1) - w)
            hi.append(dy * (side + 1) + w + 1)
        runs.append((np.array(lo), np.array(hi)))
    return runs


def _smooth(h: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Normalised 5-tap binomial smoothing of (V, S, S) ``h`` over ``mask`` (the background is
    not mixed in)."""
    w = np.array([1.0, 4.0, 6.0, 4.0, 1.0]) / 16.0

    def blur(a):
        a = np.pad(a, ((0, 0), (2, 2), (2, 2)))
        a = sum(w[i] * a[:, i:i + a.shape[1] - 4, :] for i in range(5))
        return sum(w[i] * a[:, :, i:i + a.shape[2] - 4] for i in range(5))

    m = mask.astype(np.float64)
    return np.where(mask, blur(h * m) / np.maximum(blur(m), 1e-9), 0.0)


def local_features(heights: np.ndarray, pixel: float, stride: int) -> np.ndarray:
    """(P, 3 * (SI_BINS + 2)) ring descriptors of (V, S, S) depth maps (model units; 0 = miss;
    ``pixel`` model units per pixel) at grid points ``stride`` apart inside the silhouettes."""
    size = heights.shape[-1]
    mask = heights > 0
    z = _smooth(heights.astype(np.float64), mask) / pixel  # depth in pixels
    zy, zx = np.gradient(z, axis=(1, 2))
    zxy, zxx = np.gradient(zx, axis=(1, 2))
    zyy = np.gradient(zy, axis=1)
    g = 1.0 + zx * zx + zy * zy
    gauss = (zxx * zyy - zxy * zxy) / (g * g)
    mean = ((1 + zx * zx) * zyy - 2 * zx * zy * zxy + (1 + zy * zy) * zxx) / (2 * g ** 1.5)
    disc = np.sqrt(np.maximum(mean * mean - gauss, 0.0))
    k1, k2 = mean + disc, mean - disc
    shape_index = 2.0 / np.pi * np.arctan2(k1 + k2, k1 - k2)  # in [-1, 1]
    curvedness = np.sqrt((k1 * k1 + k2 * k2) / 2.0)
    # the silhouette's rim (where the depth jumps) has no curvature to speak of
    inner = np.zeros_like(mask)
    inner[:, 1:-1, 1:-1] = (mask[:, :-2, 1:-1] & mask[:, 2:, 1:-1] & mask[:, 1:-1, :-2]
                            & mask[:, 1:-1, 2:] & mask[:, 1:-1, 1:-1])
    b = np.clip(((shape_index + 1) / 2 * SI_BINS).astype(int), 0, SI_BINS - 1)
    wgt = np.where(inner, curvedness / (curvedness + 0.1), 0.0)  # saturating curvedness weight
    chans = np.zeros((SI_BINS + 2,) + heights.shape)
    for k in range(SI_BINS):
        chans[k] = np.where(b == k, wgt, 0.0)
    chans[SI_BINS] = mask
    chans[SI_BINS + 1] = np.where(mask, z, 0.0)
    offs, onehot, count, radii, reach = _ring_offsets(size)
    chans = np.pad(chans, ((0, 0), (0, 0), (reach, reach), (reach, reach)))
    vs, ys, xs = np.nonzero(mask & (np.arange(size)[:, None] % stride == stride // 2)
                            & (np.arange(size)[None, :] % stride == stride // 2))
    if len(vs) == 0:
        return np.zeros((0, len(RINGS) * (SI_BINS + 2)))
    # Each disc is a run of pixels per row: its sum is two lookups per row in row-wise prefix
    # sums (a gather of every ring pixel took 3-10x longer on large silhouettes).
    side = size + 2 * reach
    prefix = np.zeros(chans.shape[:2] + (side, side + 1))
    np.cumsum(chans, axis=3, out=prefix[..., 1:])
    flat = prefix.reshape(len(chans), -1)
    base = (vs * side + ys + reach) * (side + 1) + xs + reach  # (P,) the point's own pixel
    discs = []
    for lo_idx, hi_idx in _disc_runs(size):
        # sum over rows dy of prefix[.., y + dy, x + w + 1] - prefix[.., y + dy, x - w]
        discs.append(flat[:, base[:, None] + hi_idx].sum(axis=2)
                     - flat[:, base[:, None] + lo_idx].sum(axis=2))
    s = np.stack([discs[0]] + [discs[r] - discs[r - 1] for r in range(1, len(discs))],
                 axis=2)  # (C, P, rings)
    hist = s[:SI_BINS] / np.maximum(s[:SI_BINS].sum(axis=0, keepdims=True), 1e-9)
    cover = s[SI_BINS] / count
    zc = z[vs, ys, xs][:, None]
    rel = (s[SI_BINS + 1] - zc * s[SI_BINS]) / np.maximum(s[SI_BINS], 1.0) / radii
    feat = np.concatenate([hist.transpose(1, 2, 0).reshape(len(vs), -1), cover, np.tanh(rel)],
                          axis=1)
    return feat


def kmeans(x: np.ndarray, k: int, iterations: int = 20, seed: int = 0) -> np.ndarray:
    """(k, D) centres of (N, D) points: k-means++ seeding, then Lloyd iterations."""
    rng = np.random.default_rng(seed)
    k = min(k, len(x))
    centres = np.empty((k, x.shape[1]))
    centres[0] = x[rng.integers(len(x))]
    d2 = ((x - centres[0]) ** 2).sum(axis=1)
    for i in range(1, k):
        total = d2.sum()
        centres[i] = x[rng.choice(len(x), p=d2 / total) if total > 0 else rng.integers(len(x))]
        d2 = np.minimum(d2, ((x - centres[i]) ** 2).sum(axis=1))
    for _ in range(iterations):
        a = assign(x, centres)
        counts = np.bincount(a, minlength=k)
        sums = np.stack([np.bincount(a, weights=x[:, j], minlength=k)
                         for j in range(x.shape[1])], axis=1)
        moved = counts > 0
        centres[moved] = sums[moved] / counts[moved, None]
    return centres


def assign(x: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """(N,) index of the nearest centre of each row of x (squared Euclidean; ``|x|^2`` is the
    same for every centre, so it is left out)."""
    c = centres.astype(x.dtype, copy=False)
    d = x @ (-2.0 * c.T)
    d += (c * c).sum(axis=1)
    return np.argmin(d, axis=1)


def js_distances(p: np.ndarray) -> np.ndarray:
    """(N, N) Jensen–Shannon divergences between the rows of (N, K) histograms (each sums to 1)."""
    n = len(p)
    out = np.empty((n, n))
    with np.errstate(divide="ignore", invalid="ignore"):
        plogp = np.where(p > 0, p * np.log(p), 0.0).sum(axis=1)
        for i in range(n):
            m = 0.5 * (p[i] + p)
            mlogm = np.where(m > 0, m * np.log(m), 0.0).sum(axis=1)
            out[i] = 0.5 * (plogp[i] + plogp) - mlogm
    return np.maximum(out, 0.0)


class LocalBagOfFeatures:
    """``views``: depth views per model (Fibonacci directions); ``size``: their side in pixels;
    ``words``: vocabulary size; ``stride``: sample grid step in pixels; ``sample``: how many
    features of the collection the vocabulary is learnt from."""

    name = "bof"

    def __init__(self, views: int = 20, size: int = 64, words: int = 128, stride: int = 3,
                 sample: int = 40000, seed: int = 0):
        if views < 1 or size < 16 or words < 2 or stride < 1:
            raise ValueError("bof needs views >= 1, size >= 16, words >= 2 and stride >= 1")
        self.views, self.size, self.words, self.stride = views, size, words, stride
        self.sample, self.seed = sample, seed

    def describe(self, shape) -> np.ndarray:
        """(P, 30) float32 local features of all views."""
        dirs = fibonacci_directions(self.views)
        maps = height_maps(shape.scene, dirs, shape.radius, self.size, shape.radius,
                           shape.threads)
        pixel = 2.0 * shape.radius / self.size
        # height maps are in [0, 1] over the cube's depth 2 * radius: back to model units
        return local_features(maps * 2.0 * shape.radius, pixel, self.stride).astype(np.float32)

    def histograms(self, features: Sequence[np.ndarray]) -> np.ndarray:
        """(N, words) word frequencies per model, with the vocabulary learnt on ``features``."""
        allf = np.concatenate([f for f in features if len(f)]).astype(np.float32)
        rng = np.random.default_rng(self.seed)
        pick = rng.choice(len(allf), size=min(self.sample, len(allf)), replace=False)
        centres = kmeans(allf[pick], self.words, seed=self.seed).astype(np.float32)
        hist = np.zeros((len(features), len(centres)))
        for i, f in enumerate(features):
            if len(f):
                hist[i] = np.bincount(assign(f, centres), minlength=len(centres))
        return hist / np.maximum(hist.sum(axis=1, keepdims=True), 1.0)

    def distances(self, features: Sequence[np.ndarray]) -> np.ndarray:
        return js_distances(self.histograms(features))
