"""Ray-cast rendering of spheres, tapered capsules and ellipsoids through a distorting lens.

Every image is first rendered as an ideal pinhole image on a padded canvas (``LensWarp``) that
covers the whole barrel-distorted field of view, then warped to the raw (distorted) image with
``cv2.remap``. The warp maps each output pixel to its ideal pinhole position with
``cv2.undistortPointsIter``, so a rendered point lands exactly where ``cv2.projectPoints`` with
the same K and D puts it. Pixel centres are at integer coordinates (OpenCV's convention).

Primitives are rasterised by their projected bounding boxes: per primitive one vectorised
ray intersection over the box, z-buffered on the ray distance (mm).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from hands3d.geometry.camera import Camera

_NEAR_MM = 20.0


@dataclass(frozen=True)
class LensWarp:
    """Padded ideal canvas of one camera and the remap to its distorted image.

    canvas_K: (3, 3) intrinsics of the canvas (K shifted by the padding offset).
    canvas_size: (width, height) of the canvas; image_size: (width, height) of the output.
    map1, map2: fixed-point maps for ``cv2.remap`` (output pixel -> canvas position).
    rays: (Hc, Wc, 3) float32 unit ray directions in the camera frame, one per canvas pixel.
    """

    camera_name: str
    canvas_K: np.ndarray
    canvas_size: tuple[int, int]
    image_size: tuple[int, int]
    map1: np.ndarray
    map2: np.ndarray
    rays: np.ndarray = field(repr=False)

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """(..., 3) camera-frame points -> (..., 2) canvas pixel positions (pinhole)."""
        p = np.asarray(points_cam, dtype=np.float64)
        K = self.canvas_K
        z = p[..., 2]
        return np.stack([K[0, 0] * p[..., 0] / z + K[0, 1] * p[..., 1] / z + K[0, 2],
                         K[1, 1] * p[..., 1] / z + K[1, 2]], axis=-1)


def ideal_positions(camera: Camera, pixels: np.ndarray) -> np.ndarray:
    """(N, 2) distorted pixels -> (N, 2) ideal pinhole pixels (same K), tight iterative inverse."""
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    pts = np.ascontiguousarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
    out = cv2.undistortPointsIter(pts, camera.K, camera.dist, None, camera.K, criteria)
    return out.reshape(-1, 2)


@functools.lru_cache(maxsize=8)
def _cached_warp(name: str, K: tuple, dist: tuple, size: tuple[int, int], margin_px: int) -> LensWarp:
    camera = Camera(name, np.array(K).reshape(3, 3), np.array(dist), np.eye(3), np.zeros(3), size)
    w, h = size
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    ideal = ideal_positions(camera, np.stack([u.ravel(), v.ravel()], axis=-1))
    lo = np.floor(ideal.min(axis=0)) - margin_px
    hi = np.ceil(ideal.max(axis=0)) + margin_px
    offset = -lo  # canvas = ideal + offset
    wc, hc = int(hi[0] - lo[0]) + 1, int(hi[1] - lo[1]) + 1
    map_xy = (ideal + offset).reshape(h, w, 2).astype(np.float32)
    map1, map2 = cv2.convertMaps(map_xy, None, cv2.CV_16SC2)
    canvas_K = camera.K.copy()
    canvas_K[0, 2] += offset[0]
    canvas_K[1, 2] += offset[1]
    uc, vc = np.meshgrid(np.arange(wc, dtype=np.float64), np.arange(hc, dtype=np.float64))
    y = (vc - canvas_K[1, 2]) / canvas_K[1, 1]
    x = (uc - canvas_K[0, 2] - canvas_K[0, 1] * y) / canvas_K[0, 0]
    rays = np.stack([x, y, np.ones_like(x)], axis=-1)
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    rays = rays.astype(np.float32)
    rays.setflags(write=False)
    return LensWarp(name, canvas_K, (wc, hc), (w, h), map1, map2, rays)


def lens_warp(camera: Camera, margin_px: int = 6) -> LensWarp:
    """The canvas and remap of ``camera`` (computed once per distinct intrinsics, then cached)."""
    if camera.image_size is None:
        raise ValueError(f"camera {camera.name}: image_size is needed to render")
    return _cached_warp(camera.name, tuple(camera.K.ravel()), tuple(camera.dist.ravel()),
                        tuple(camera.image_size), margin_px)


@dataclass
class Solids:
    """Primitives in the camera frame (mm) with albedo (BGR, 0-1) and specular strength.

    Columns per kind (``PRIMITIVES``): sphere: c (S, 3) centre, r (S,) radius; cone: a (C, 3), b (C, 3), ra (C,),
    rb (C,); ellipsoid: c (E, 3) centre, axes (E, 3, 3) with semi-axis vectors as columns, tone (E, 6); every
    kind: col (N, 4).
    """

    columns: dict[str, dict[str, list]] = field(
        default_factory=lambda: {kind: {name: [] for name in names} for kind, names in PRIMITIVES.items()})

    def count(self, kind: str) -> int:
        """Number of primitives of `kind` ("sphere", "cone", "ellipsoid")."""
        return len(self.columns[kind]["col"])

    def array(self, kind: str, name: str, dtype: Any = None) -> np.ndarray:
        """One column of one kind as an array (N, ...)."""
        return np.asarray(self.columns[kind][name], dtype=dtype)

    def _extend(self, kind: str, **values: np.ndarray) -> None:
        for name, value in values.items():
            self.columns[kind][name].extend(value)

    def add_spheres(self, c: np.ndarray, r: np.ndarray, colour: np.ndarray) -> None:
        c = np.atleast_2d(c)
        self._extend("sphere", c=c, r=np.broadcast_to(r, (len(c),)), col=np.broadcast_to(colour, (len(c), 4)))

    def add_cones(self, a: np.ndarray, b: np.ndarray, ra: np.ndarray, rb: np.ndarray,
                  colour: np.ndarray) -> None:
        a = np.atleast_2d(a)
        self._extend("cone", a=a, b=np.atleast_2d(b), ra=np.broadcast_to(ra, (len(a),)),
                     rb=np.broadcast_to(rb, (len(a),)), col=np.broadcast_to(colour, (len(a), 4)))

    def add_ellipsoids(self, c: np.ndarray, axes: np.ndarray, colour: np.ndarray,
                       tone: np.ndarray | None = None) -> None:
        """tone: (6,) or (E, 6) unit direction + second albedo: the surface whose normal points along
        the direction takes the second colour (e.g. the lighter palm side); NaN or None for none."""
        c = np.atleast_2d(c)
        self._extend("ellipsoid", c=c, axes=np.asarray(axes).reshape(-1, 3, 3),
                     col=np.broadcast_to(colour, (len(c), 4)),
                     tone=np.broadcast_to(np.full(6, np.nan) if tone is None else tone, (len(c), 6)))

    def extend(self, other: "Solids") -> None:
        """Add every primitive of ``other`` (same frame) after this one's."""
        for kind, columns in other.columns.items():
            for name, values in columns.items():
                self.columns[kind][name].extend(values)

    def transformed(self, R: np.ndarray, T: np.ndarray) -> "Solids":
        """The same solids after x -> R x + T (e.g. scene frame -> camera frame)."""
        out = Solids()
        if self.count("sphere"):
            out.add_spheres(self.array("sphere", "c") @ R.T + T, self.array("sphere", "r"),
                            self.array("sphere", "col"))
        if self.count("cone"):
            out.add_cones(self.array("cone", "a") @ R.T + T, self.array("cone", "b") @ R.T + T,
                          self.array("cone", "ra"), self.array("cone", "rb"), self.array("cone", "col"))
        if self.count("ellipsoid"):
            tone = np.array(self.columns["ellipsoid"]["tone"], dtype=np.float64)
            tone[:, :3] = tone[:, :3] @ R.T
            out.add_ellipsoids(self.array("ellipsoid", "c") @ R.T + T,
                               np.einsum("ij,njk->nik", R, self.array("ellipsoid", "axes")),
                               self.array("ellipsoid", "col"), tone)
        return out


#: the columns of each kind of primitive in ``Solids``
PRIMITIVES = {"sphere": ("c", "r", "col"), "cone": ("a", "b", "ra", "rb", "col"),
              "ellipsoid": ("c", "axes", "col", "tone")}


def _boxes(warp: LensWarp, corners: np.ndarray) -> np.ndarray:
    """(N, M, 3) camera-frame corner points of convex hulls -> (N, 4) int boxes x0, y0, x1, y1.

    Boxes of primitives reaching behind the near plane or outside the canvas come out empty.
    """
    wc, hc = warp.canvas_size
    z = corners[..., 2]
    ok = np.all(z > _NEAR_MM, axis=-1)
    zs = np.where(z > _NEAR_MM, z, 1.0)
    uv = warp.project(np.concatenate([corners[..., :2], zs[..., None]], axis=-1))
    x0 = np.floor(uv[..., 0].min(axis=-1))
    x1 = np.ceil(uv[..., 0].max(axis=-1)) + 1
    y0 = np.floor(uv[..., 1].min(axis=-1))
    y1 = np.ceil(uv[..., 1].max(axis=-1)) + 1
    boxes = np.stack([np.clip(x0, 0, wc), np.clip(y0, 0, hc), np.clip(x1, 0, wc), np.clip(y1, 0, hc)],
                     axis=-1).astype(np.int64)
    boxes[~ok] = 0
    return boxes


_CUBE = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)


@dataclass(frozen=True)
class Lighting:
    """Directional light in the camera frame (unit vector towards the light) and shading terms."""

    to_light: np.ndarray
    ambient: float = 0.38
    diffuse: float = 0.62
    wrap: float = 0.35
    shininess: float = 24.0


class Rasterizer:
    """Z-buffered ray casting of ``Solids`` onto the canvas of one ``LensWarp``.

    Shading: wrapped Lambert from one directional light, ambient term, a slight darkening towards
    grazing view angles and a Blinn-Phong highlight whose strength is the 4th colour entry.
    """

    def __init__(self, warp: LensWarp, background_bgr: np.ndarray, background_depth_mm: np.ndarray,
                 lighting: Lighting) -> None:
        hc_wc = (warp.canvas_size[1], warp.canvas_size[0])
        if background_bgr.shape[:2] != hc_wc or background_depth_mm.shape != hc_wc:
            raise ValueError(f"camera {warp.camera_name}: background must be {hc_wc}, "
                             f"got {background_bgr.shape[:2]} and {background_depth_mm.shape}")
        self.warp = warp
        self.background = background_bgr.astype(np.float32)
        self.background_depth = background_depth_mm.astype(np.float32)
        self.lighting = lighting
        L = np.asarray(lighting.to_light, dtype=np.float64)
        self._L = (L / np.linalg.norm(L)).astype(np.float32)
        self._rdl = warp.rays @ self._L  # (Hc, Wc) ray . light
        # half-resolution level (every other canvas pixel) for large, smooth solids
        self._rays2 = np.ascontiguousarray(warp.rays[::2, ::2])
        self._rdl2 = np.ascontiguousarray(self._rdl[::2, ::2])
        self._refresh_half_resolution()

    def _refresh_half_resolution(self) -> None:
        self._bg2 = np.ascontiguousarray(self.background[::2, ::2])
        self._bgz2 = np.ascontiguousarray(self.background_depth[::2, ::2])

    def add_static(self, solids: Solids) -> None:
        """Draw solids that never move (e.g. torsos) into the background once."""
        self.draw(self.background, self.background_depth, solids)
        self._refresh_half_resolution()

    def _shade(self, nl: np.ndarray, nv: np.ndarray, rdl: np.ndarray, col: np.ndarray) -> np.ndarray:
        """Per-pixel n.L, n.V (V = -ray), ray.L (k,) and albedo BGR + specular, (4,) or per pixel
        (k, 4) -> (k, 3) BGR 0-255."""
        lt = self.lighting
        lam = np.clip((nl + lt.wrap) * (1.0 / (1.0 + lt.wrap)), 0.0, 1.0)
        # half vector H = (L + V) / |L + V|, |L + V|^2 = 2 - 2 ray.L
        ndh = np.clip((nl + nv) / np.sqrt(np.maximum(2.0 - 2.0 * rdl, 1e-6)), 0.0, 1.0)
        shade = (lt.ambient + lt.diffuse * lam) * (0.82 + 0.18 * np.clip(nv, 0.0, 1.0))
        albedo, spec = (col[:3], col[3]) if col.ndim == 1 else (col[:, :3], col[:, 3])
        out = (255.0 * shade)[:, None] * albedo
        if np.any(spec > 0):
            out += (255.0 * spec * ndh ** lt.shininess)[:, None]
        return out

    def render(self, solids: Solids, coarse: Solids | None = None) -> np.ndarray:
        """Canvas image (Hc, Wc, 3) float32 BGR 0-255 of the solids over the background.

        coarse: large smooth solids (sleeves) rendered at half resolution and upsampled first;
        ``solids`` are then z-buffered against them at full resolution.
        """
        img = self.background.copy()
        zbuf = self.background_depth.copy()
        if coarse is not None:
            img2 = self._bg2.copy()
            z2 = self._bgz2.copy()
            self.draw(img2, z2, coarse, level=1)
            covered = z2 < self._bgz2
            rows = np.flatnonzero(covered.any(axis=1))
            if rows.size:
                cols = np.flatnonzero(covered.any(axis=0))
                r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
                hc, wc = zbuf.shape
                y0, y1, x0, x1 = 2 * r0, min(2 * r1, hc), 2 * c0, min(2 * c1, wc)
                size = (2 * (c1 - c0), 2 * (r1 - r0))
                # nearest for the mask and depth (exact pixel replication), linear for the colour
                up = cv2.resize(covered[r0:r1, c0:c1].view(np.uint8), size,
                                interpolation=cv2.INTER_NEAREST)[:y1 - y0, :x1 - x0]
                z_up = cv2.resize(z2[r0:r1, c0:c1], size, interpolation=cv2.INTER_NEAREST)[:y1 - y0, :x1 - x0]
                col_up = cv2.resize(img2[r0:r1, c0:c1], size, interpolation=cv2.INTER_LINEAR)[:y1 - y0, :x1 - x0]
                up &= (z_up < zbuf[y0:y1, x0:x1]).view(np.uint8)
                cv2.copyTo(z_up, up, zbuf[y0:y1, x0:x1])
                cv2.copyTo(col_up, up, img[y0:y1, x0:x1])
        self.draw(img, zbuf, solids)
        return img

    def draw(self, img: np.ndarray, zbuf: np.ndarray, solids: Solids, level: int = 0) -> None:
        """Z-buffer ``solids`` into ``img`` (Hc, Wc, 3) and ``zbuf`` (Hc, Wc) in place.

        level 1 draws on the half-resolution canvas (every other pixel of the full canvas).

        Primitives are drawn front to back (nearest first), so hidden pixels are rarely shaded.
        Long tapered capsules are split into shorter ones (exactly the same solid) to tighten boxes.
        """
        L = self._L
        items: list[tuple[float, int, object, np.ndarray, np.ndarray]] = []  # (zmin, order, prim, box, col)
        if solids.count("sphere"):
            c = solids.array("sphere", "c", np.float64)
            r = solids.array("sphere", "r", np.float64)
            cols = solids.array("sphere", "col", np.float32)
            boxes = _boxes(self.warp, c[:, None, :] + r[:, None, None] * _CUBE[None])
            for i in range(len(c)):
                items.append((c[i, 2] - r[i], len(items), Sphere(c[i], r[i], L), boxes[i], cols[i]))
        if solids.count("cone"):
            shape = (solids.array("cone", name, np.float64) for name in ("a", "b", "ra", "rb"))
            pa, pb, ra, rb, cols = _split_cones(*shape, solids.array("cone", "col", np.float32))
            corners = np.concatenate([pa[:, None] + ra[:, None, None] * _CUBE[None],
                                      pb[:, None] + rb[:, None, None] * _CUBE[None]], axis=1)
            boxes = _boxes(self.warp, corners)
            zmin = np.minimum(pa[:, 2] - ra, pb[:, 2] - rb)
            for i in range(len(pa)):
                items.append((zmin[i], len(items), RoundCone(pa[i], pb[i], ra[i], rb[i], L), boxes[i], cols[i]))
        if solids.count("ellipsoid"):
            c = solids.array("ellipsoid", "c", np.float64)
            A = solids.array("ellipsoid", "axes", np.float64)
            cols = solids.array("ellipsoid", "col", np.float32)
            tones = solids.array("ellipsoid", "tone", np.float32)
            boxes = _boxes(self.warp, c[:, None, :] + np.einsum("nij,mj->nmi", A, _CUBE))
            for i in range(len(c)):
                tone = None if np.isnan(tones[i]).any() else tones[i]
                items.append((c[i, 2] - np.linalg.norm(A[i], axis=0).max(), len(items),
                              Ellipsoid(c[i], A[i], L, tone), boxes[i], cols[i]))
        items.sort(key=lambda it: (it[0], it[1]))
        rays, rdl = (self.warp.rays, self._rdl) if level == 0 else (self._rays2, self._rdl2)
        for _, _, prim, box, col in items:
            x0, y0, x1, y1 = box if level == 0 else (box[0] // 2, box[1] // 2, (box[2] + 1) // 2, (box[3] + 1) // 2)
            if x1 <= x0 or y1 <= y0:
                continue
            rd = rays[y0:y1, x0:x1]
            t = prim.intersect(rd)
            zb = zbuf[y0:y1, x0:x1]
            hit = t < zb
            if not hit.any():
                continue
            rl = rdl[y0:y1, x0:x1]
            nl, nv = prim.shading_terms(rd, rl, hit)
            zb[hit] = t[hit]
            albedo = prim.albedo(col) if isinstance(prim, Ellipsoid) and prim.tone is not None else col
            img[y0:y1, x0:x1][hit] = self._shade(nl, nv, rl[hit], albedo)

    def finish(self, canvas: np.ndarray, noise: np.ndarray | None = None, blur_sigma: float = 0.7) -> np.ndarray:
        """Canvas -> distorted output image (H, W, 3) uint8: remap, optical blur, sensor noise.

        noise: (H, W, 3) int16 (or None) added after the blur.
        """
        out = cv2.remap(cv2.convertScaleAbs(canvas), self.warp.map1, self.warp.map2,
                        cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        if blur_sigma > 0:
            out = cv2.GaussianBlur(out, (0, 0), blur_sigma)
        if noise is not None:
            out = np.clip(out.astype(np.int16) + noise, 0, 255).astype(np.uint8)
        return out


def _split_cones(pa, pb, ra, rb, cols, max_len_mm: float = 90.0):
    """Split round cones longer than ``max_len_mm`` into equal pieces (the union is the same solid).

    The round cone is the union of the spheres interpolated linearly between its end spheres, so
    consecutive pieces cover it exactly. Returns pa, pb (N, 3), ra, rb (N,), cols (N, 4).
    """
    length = np.linalg.norm(pb - pa, axis=-1)
    pieces = np.maximum(1, np.ceil(length / max_len_mm)).astype(int)
    idx = np.repeat(np.arange(len(pa)), pieces)
    k = np.concatenate([np.arange(p) for p in pieces])
    n = pieces[idx]
    s0, s1 = k / n, (k + 1) / n
    d = pb[idx] - pa[idx]
    return (pa[idx] + s0[:, None] * d, pa[idx] + s1[:, None] * d,
            ra[idx] + s0 * (rb[idx] - ra[idx]), ra[idx] + s1 * (rb[idx] - ra[idx]), cols[idx])


def _inv3(A: np.ndarray) -> np.ndarray:
    """Inverse of a (3, 3) matrix by the adjugate (avoids LAPACK's per-call overhead)."""
    a, b, c = A[:, 0], A[:, 1], A[:, 2]
    bc, ca, ab = np.cross(b, c), np.cross(c, a), np.cross(a, b)
    return np.stack([bc, ca, ab]) / float(a @ bc)


class Sphere:
    """Sphere (camera frame, mm); rays start at the origin."""

    def __init__(self, c: np.ndarray, r: float, L: np.ndarray) -> None:
        self.c = np.asarray(c, dtype=np.float32)
        self.r = float(r)
        self.cL = float(self.c @ L)

    def intersect(self, rd: np.ndarray) -> np.ndarray:
        """Ray distance (...,) along unit rays ``rd`` (..., 3); NaN where missed."""
        self._b = b = rd @ self.c
        h = b * b - np.float32(float(self.c @ self.c) - self.r * self.r)
        with np.errstate(invalid="ignore"):
            self._t = b - np.sqrt(h)
        return self._t

    def shading_terms(self, rd: np.ndarray, rdl: np.ndarray, hit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """n.L and n.V (k,) at the pixels ``hit`` of the last ``intersect``."""
        t, b = self._t[hit], self._b[hit]
        inv = 1.0 / self.r
        return (t * rdl[hit] - self.cL) * inv, (b - t) * inv


class Ellipsoid:
    """Ellipsoid with centre c (3,) and axes A (3, 3) (semi-axis vectors as columns), camera frame."""

    def __init__(self, c: np.ndarray, A: np.ndarray, L: np.ndarray, tone: np.ndarray | None = None) -> None:
        self.Ainv = _inv3(np.asarray(A, dtype=np.float64)).astype(np.float32)
        self.cl = self.Ainv @ np.asarray(c, dtype=np.float32)
        self.L = L
        self.tone = tone

    def albedo(self, col: np.ndarray) -> np.ndarray:
        """(k, 4) per-pixel albedo of the last shaded pixels: ``col`` blended towards the tone colour
        where the normal points along the tone direction."""
        s = np.clip((self._n @ self.tone[:3] + 0.15) / 0.6, 0.0, 1.0)
        s = s * s * (3 - 2 * s)
        out = np.empty((len(s), 4), dtype=np.float32)
        out[:, :3] = col[:3] + s[:, None] * (self.tone[3:] - col[:3])
        out[:, 3] = col[3]
        return out

    def intersect(self, rd: np.ndarray) -> np.ndarray:
        """Ray distance (...,) along unit rays ``rd`` (..., 3); NaN where missed."""
        self._dl = dl = rd @ self.Ainv.T
        a = np.einsum("...i,...i->...", dl, dl)
        b = dl @ self.cl
        h = b * b - a * np.float32(float(self.cl @ self.cl) - 1.0)
        with np.errstate(invalid="ignore"):
            self._t = (b - np.sqrt(h)) / a
        return self._t

    def normals(self, hit: np.ndarray) -> np.ndarray:
        """Unit outward normals (k, 3) at the pixels ``hit`` of the last ``intersect``."""
        q = self._t[hit][:, None] * self._dl[hit] - self.cl
        n = q @ self.Ainv
        return n / (np.linalg.norm(n, axis=-1, keepdims=True) + 1e-12)

    def shading_terms(self, rd: np.ndarray, rdl: np.ndarray, hit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """n.L and n.V (k,) at the pixels ``hit`` of the last ``intersect``."""
        self._n = n = self.normals(hit)
        return n @ self.L, -np.einsum("ki,ki->k", n, rd[hit])


class RoundCone:
    """Tapered capsule: convex hull of sphere (pa, ra) and sphere (pb, rb), camera frame (mm).

    Closed-form ray intersection for rays from the origin, after I. Quilez's round-cone formula;
    the shading terms come from per-pixel scalars only (no per-pixel normal vectors).
    """

    def __init__(self, pa: np.ndarray, pb: np.ndarray, ra: float, rb: float, L: np.ndarray | None = None) -> None:
        pa = np.asarray(pa, dtype=np.float64)
        pb = np.asarray(pb, dtype=np.float64)
        if ra < rb:  # larger sphere first
            pa, pb, ra, rb = pb, pa, rb, ra
        self.pa, self.pb, self.ra, self.rb = pa, pb, float(ra), float(rb)
        ba = pb - pa
        self.rr = self.ra - self.rb
        self.m0 = float(ba @ ba)
        self.m1 = float(-ba @ pa)
        self.m5 = float(pa @ pa)
        self.m7 = float(pb @ pb)
        self.d2 = self.m0 - self.rr * self.rr
        self.ba32 = ba.astype(np.float32)
        self.pa32 = pa.astype(np.float32)
        self.pb32 = pb.astype(np.float32)
        L = np.zeros(3) if L is None else np.asarray(L, dtype=np.float64)
        self.paL, self.pbL, self.baL = float(pa @ L), float(pb @ L), float(ba @ L)

    def intersect(self, rd: np.ndarray) -> np.ndarray:
        """Ray distance (...,) along unit rays ``rd`` (..., 3); NaN where missed."""
        ra, rb, rr, d2, m0, m1, m5, m7 = self.ra, self.rb, self.rr, self.d2, self.m0, self.m1, self.m5, self.m7
        with np.errstate(invalid="ignore", divide="ignore"):
            self._m3 = m3 = rd @ -self.pa32               # rd . oa
            if d2 <= 1e-6:  # one sphere contains the other
                self._t = -m3 - np.sqrt(m3 * m3 - np.float32(m5 - ra * ra))
                self._region = np.ones(rd.shape[:-1], dtype=np.int8)
                return self._t
            self._m2 = m2 = rd @ self.ba32
            self._m6 = m6 = m3 - m2                       # rd . ob
            k2 = np.float32(d2) - m2 * m2
            k1 = np.float32(d2) * m3
            k1 += m2 * np.float32(-m1 + rr * ra)
            k0 = np.float32(d2 * m5 - m1 * m1 + 2.0 * m1 * rr * ra - m0 * ra * ra)
            h = k1 * k1
            h -= k0 * k2
            # a ray that misses the cone's infinite surface misses both spheres too: NaN propagates
            tb = -np.sqrt(h)
            tb -= k1
            tb /= k2
            self._y = y = tb * m2
            y += np.float32(m1 - ra * rr)
            body = (y > 0) & (y < d2)
            t1 = -m3 - np.sqrt(m3 * m3 - np.float32(m5 - ra * ra))
            t2 = -m6 - np.sqrt(m6 * m6 - np.float32(m7 - rb * rb))
            capb = ~(t1 <= t2) & (t2 == t2)
            caps = np.where(capb, t2, t1)
            self._t = np.where(body, tb, caps)
        # 0 body, 1 sphere a, 2 sphere b
        self._region = np.where(body, 0, np.where(capb, 2, 1)).astype(np.int8)
        return self._t

    def shading_terms(self, rd: np.ndarray, rdl: np.ndarray, hit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """n.L and n.V (k,) at the pixels ``hit`` of the last ``intersect``."""
        t = self._t[hit]
        region = self._region[hit]
        m3 = self._m3[hit]
        rl = rdl[hit]
        nl = (t * rl - self.paL) * (1.0 / self.ra)
        nv = -(t + m3) * (1.0 / self.ra)
        if self.d2 <= 1e-6:
            return nl, nv
        m2, m6, y = self._m2[hit], self._m6[hit], self._y[hit]
        d2 = np.float32(self.d2)
        # body normal (unnormalised): d2 (P - pa) - ba y, with P = t rd
        bl = d2 * (t * rl - self.paL) - self.baL * y
        bv = d2 * (t + m3) - m2 * y
        bn2 = d2 * d2 * (t * t + 2 * t * m3 + self.m5) - 2 * d2 * y * (t * m2 + self.m1) + y * y * self.m0
        inv = 1.0 / np.sqrt(np.maximum(bn2, 1e-12))
        body = region == 0
        capb = region == 2
        nl = np.where(body, bl * inv, np.where(capb, (t * rl - self.pbL) * (1.0 / self.rb), nl))
        nv = np.where(body, -bv * inv, np.where(capb, -(t + m6) * (1.0 / self.rb), nv))
        return nl, nv
