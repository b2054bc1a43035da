"""First-person camera renderer: a column caster compiled with numba.

Every wall, box face and cylinder is projected once per frame onto the columns it spans;
each column keeps its hits sorted by depth and paints them back to front from the first
full-height one, so a desk hides the floor behind it and the wall shows above it. Floors
come from a pre-baked texture raster of the map, ceilings from the ceiling material.
Shading: a light per face orientation and a fog that darkens with distance; `Look` sets
them, the camera's height and field of view, and the image's colour grading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from errors import UsageError
from sim.mapfile import Box, Cylinder, MapSpec
from sim.textures import TEXELS_PER_METRE, TILE, texture_atlas
from sim.world import World

CAMERA_HEIGHT = 0.35  # m above the floor (docs/architecture.md)
HFOV = math.pi / 2  # 90 degrees horizontal
NEAR = 0.02
MAX_HITS = 24  # per column; the farthest is dropped beyond that
FOG_PER_METRE = 0.07
FLOOR_RASTER_RES = 0.04  # m per texel of the baked floor
VOID_COLOR = np.array([40, 40, 40], dtype=np.uint8)  # under walls, outside every region


@dataclass(frozen=True)
class Look:
    """How the camera sees a floor: its mounting, the light, the fog and the image's colour.
    The default is the contract's camera (0.35 m, 90°) under the fixed light; appearance
    randomization (sim.appearance) draws others for collection."""

    camera_height: float = CAMERA_HEIGHT
    hfov: float = HFOV
    fog_per_metre: float = FOG_PER_METRE
    fog_color: tuple[float, float, float] = (18.0, 18.0, 22.0)
    light: tuple[float, float] = (0.6, 0.8)  # direction in the map's x-y plane
    brightness: float = 1.0
    contrast: float = 1.0
    tint: tuple[float, float, float] = (1.0, 1.0, 1.0)

    @property
    def graded(self) -> bool:
        return (self.brightness, self.contrast, self.tint) != (1.0, 1.0, (1.0, 1.0, 1.0))

    @property
    def gain(self) -> np.ndarray:
        """Each channel's factor after the contrast: brightness times tint."""
        return self.brightness * np.asarray(self.tint, dtype=np.float64)


DEFAULT_LOOK = Look()


class Renderer:
    """Renders the view from a pose: `render((x, y, yaw)) -> (H, W, 3) uint8`.

    `binning=2` is a camera that reads out 2x2 blocks of its width x height pixels as one
    (their rounded mean): the image is half its size each way. Evaluation renders the
    policy's input that way, the blocks averaged on the render's own threads (no
    full-size frame for every robot written out and read back)."""

    def __init__(self, world: World | MapSpec, width: int = 320, height: int = 240,
                 look: Look = DEFAULT_LOOK, binning: int = 1):
        if width < 8 or height < 8:
            raise UsageError(f"image size must be at least 8x8, got {width}x{height}")
        if binning not in (1, 2) or width % binning or height % binning:
            raise UsageError(f"binning is 1 or 2 and divides the image size, got {binning} "
                             f"for {width}x{height}")
        self.world = world if isinstance(world, World) else World(world)
        self.width, self.height = width, height
        self.binning = binning
        self.look = look
        self.focal = (width / 2) / math.tan(look.hfov / 2)
        light = np.asarray(look.light, dtype=np.float64)
        self._light = light / (np.linalg.norm(light) or 1.0)
        self._fog_color = np.asarray(look.fog_color, dtype=np.float64)
        spec = self.world.spec
        self._tex, index = texture_atlas(spec.materials)
        self._build_primitives(spec, index)
        self._ceiling = index[spec.ceiling] if spec.ceiling else -1
        self._floor, self._floor_origin = _bake_floor(self.world, self._tex, index)
        self._rows = _row_tables(height, self.focal, spec.wall_height, look.camera_height,
                                 look.fog_per_metre)
        self._hits_s = np.empty((width, MAX_HITS))
        self._hits_u = np.empty((width, MAX_HITS))
        self._hits_p = np.empty((width, MAX_HITS), dtype=np.int64)
        self._hits_n = np.empty(width, dtype=np.int64)
        self._full = np.empty((height, width, 3), dtype=np.uint8) if binning > 1 else None

    @property
    def image_size(self) -> tuple[int, int]:
        """(width, height) of the images it returns: the camera's over its binning."""
        return self.width // self.binning, self.height // self.binning

    def _build_primitives(self, spec: MapSpec, index: dict[str, int]) -> None:
        segs, heights, mats, onesided = [], [], [], []
        for w in spec.walls:
            segs.append((*w.start, *w.end))
            heights.append(spec.wall_height)
            mats.append(index[w.material])
            onesided.append(False)
        circles = []
        for ob in spec.obstacles:
            if isinstance(ob, Box):
                c = ob.corners()
                for a, b in zip(c, c[1:] + c[:1]):
                    segs.append((*a, *b))
                    heights.append(ob.height)
                    mats.append(index[ob.material])
                    onesided.append(True)
            elif isinstance(ob, Cylinder):
                circles.append((*ob.center, ob.radius, ob.height, index[ob.material]))
        s = np.asarray(segs, dtype=np.float64).reshape(-1, 4)
        normal = np.stack([s[:, 3] - s[:, 1], -(s[:, 2] - s[:, 0])], axis=1)
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        self._segs = s
        self._seg_h = np.asarray(heights, dtype=np.float64)
        self._seg_mat = np.asarray(mats, dtype=np.int64)
        self._seg_onesided = np.asarray(onesided, dtype=np.bool_)
        self._seg_shade = 0.72 + 0.28 * np.abs(normal @ self._light)
        c = np.asarray(circles, dtype=np.float64).reshape(-1, 5)
        self._circ = np.ascontiguousarray(c[:, :4])
        self._circ_mat = c[:, 4].astype(np.int64)

    def render(self, pose, out: np.ndarray | None = None) -> np.ndarray:
        if out is None:
            w, h = self.image_size
            out = np.empty((h, w, 3), dtype=np.uint8)
        x, y, yaw = (float(v) for v in pose)
        full = out if self._full is None else self._full
        _render(full, x, y, yaw, *self._scene(), self._hits_s, self._hits_u, self._hits_p,
                self._hits_n)
        if self.look.graded:
            _grade_pixels(full, self.look.contrast, self.look.gain)
        if self._full is not None:
            _bin2(full, out)
        return out

    def render_many(self, poses: np.ndarray, out: np.ndarray, which: np.ndarray) -> None:
        """Render robot `which[j]`'s view from `poses[which[j]]` into `out[which[j]]`, the
        robots spread over numba's threads (the same pixels as `render`, one by one)."""
        which = np.ascontiguousarray(which, dtype=np.int64)
        look = self.look
        _render_many(out, np.ascontiguousarray(poses, dtype=np.float64), which, self.binning,
                     look.graded, look.contrast, look.gain, *self._scene())

    def _scene(self) -> tuple:
        """`_render`'s arguments after the pose: the camera and the floor's primitives."""
        look = self.look
        return (self.focal, look.camera_height, self.world.spec.wall_height,
                self._segs, self._seg_h, self._seg_mat, self._seg_onesided, self._seg_shade,
                self._circ, self._circ_mat, self._tex, TEXELS_PER_METRE, self._ceiling,
                self._floor, self._floor_origin[0], self._floor_origin[1], 1.0 / FLOOR_RASTER_RES,
                *self._rows, look.fog_per_metre, self._fog_color, self._light[0], self._light[1])


@numba.njit(cache=True, nogil=True)
def _bin2(src, dst):
    """dst[y, x] = the rounded mean of src's 2x2 block at (2y, 2x)."""
    for y in range(dst.shape[0]):
        for x in range(dst.shape[1]):
            for k in range(3):
                s = (np.uint16(src[2 * y, 2 * x, k]) + src[2 * y, 2 * x + 1, k]
                     + src[2 * y + 1, 2 * x, k] + src[2 * y + 1, 2 * x + 1, k])
                dst[y, x, k] = (s + 2) >> 2


@numba.njit(cache=True, nogil=True)
def _grade_pixels(img, contrast, gain):
    """Brightness, contrast (about the image's mean) and tint (`Look.gain`), in place."""
    H, W = img.shape[0], img.shape[1]
    total = 0.0
    for r in range(H):
        for c in range(W):
            for k in range(3):
                total += img[r, c, k]
    mean = total / (H * W * 3)
    for r in range(H):
        for c in range(W):
            for k in range(3):
                v = ((img[r, c, k] - mean) * contrast + mean) * gain[k]
                img[r, c, k] = int(min(max(v, 0.0), 255.0))


def _bake_floor(world: World, tex: np.ndarray, index: dict[str, int]):
    """Floor colours of every region sampled on a fine grid, so a floor pixel is one lookup."""
    xmin, ymin, xmax, ymax = world.spec.bounds()
    nx = int(math.ceil((xmax - xmin) / FLOOR_RASTER_RES)) + 1
    ny = int(math.ceil((ymax - ymin) / FLOOR_RASTER_RES)) + 1
    gx = xmin + (np.arange(nx) + 0.5) * FLOOR_RASTER_RES
    gy = ymin + (np.arange(ny) + 0.5) * FLOOR_RASTER_RES
    xs, ys = np.meshgrid(gx, gy)
    img = np.broadcast_to(VOID_COLOR, (ny, nx, 3)).copy()
    iu = (np.floor(xs * TEXELS_PER_METRE).astype(np.int64)) % TILE
    iv = (np.floor(ys * TEXELS_PER_METRE).astype(np.int64)) % TILE
    region = world.region_index(xs, ys)
    for k, r in enumerate(world.regions):
        inside = region == k
        img[inside] = tex[index[r.floor]][iv[inside], iu[inside]]
    return img, (xmin, ymin)


def _row_tables(height: int, focal: float, wall_height: float, cam_h: float = CAMERA_HEIGHT,
                fog_k: float = FOG_PER_METRE):
    """Per image row: distance along the view axis to the floor / ceiling and its fog."""
    cy = height / 2
    dy = np.arange(height) + 0.5 - cy
    with np.errstate(divide="ignore"):
        floor_z = np.where(dy > 0, focal * cam_h / dy, np.inf)
        ceil_z = np.where(dy < 0, focal * (wall_height - cam_h) / -dy, np.inf)
    fog = lambda z: 1.0 - np.exp(-fog_k * np.where(np.isfinite(z), z, 1e3))  # noqa: E731
    return floor_z, fog(floor_z), ceil_z, fog(ceil_z)


@numba.njit(cache=True)
def _insert_hit(c, s, u, prim, hs, hu, hp, hn):
    n = hn[c]
    if n < hs.shape[1]:
        hs[c, n], hu[c, n], hp[c, n] = s, u, prim
        hn[c] = n + 1
        return
    far = 0
    for i in range(1, n):
        if hs[c, i] > hs[c, far]:
            far = i
    if s < hs[c, far]:
        hs[c, far], hu[c, far], hp[c, far] = s, u, prim


@numba.njit(cache=True, fastmath=True, nogil=True)  # nogil: robots' own looks draw on threads
def _render(out, x, y, yaw, f, cam_h, wall_h, segs, seg_h, seg_mat, seg_onesided, seg_shade,
            circ, circ_mat, tex, tex_ppm, ceil_mat, floor_img, fx0, fy0, f_ppm,
            floor_z, floor_fog, ceil_z, ceil_fog, fog_k, fog_color, lx, ly, hs, hu, hp, hn):
    H, W = out.shape[0], out.shape[1]
    T = tex.shape[1]
    cxp, cyp = W / 2.0, H / 2.0
    fx, fy = math.cos(yaw), math.sin(yaw)  # forward
    rx, ry = math.sin(yaw), -math.cos(yaw)  # right
    nseg = segs.shape[0]
    hn[:] = 0

    # 1. project every visible segment onto its column span
    for k in range(nseg):
        ax, ay, bx, by = segs[k, 0], segs[k, 1], segs[k, 2], segs[k, 3]
        if seg_onesided[k] and (x - ax) * (by - ay) - (y - ay) * (bx - ax) <= 0.0:
            continue  # back face of a box
        za = (ax - x) * fx + (ay - y) * fy
        ra = (ax - x) * rx + (ay - y) * ry
        zb = (bx - x) * fx + (by - y) * fy
        rb = (bx - x) * rx + (by - y) * ry
        if za < NEAR and zb < NEAR:
            continue
        za2, ra2, zb2, rb2 = za, ra, zb, rb
        if za < NEAR:
            t = (NEAR - za) / (zb - za)
            za2, ra2 = NEAR, ra + t * (rb - ra)
        elif zb < NEAR:
            t = (NEAR - zb) / (za - zb)
            zb2, rb2 = NEAR, rb + t * (ra - rb)
        ca = cxp + f * ra2 / za2
        cb = cxp + f * rb2 / zb2
        lo, hi = min(ca, cb), max(ca, cb)
        c0 = max(0, int(math.ceil(lo - 0.5)) - 1)
        c1 = min(W - 1, int(math.floor(hi - 0.5)) + 1)
        ez, er = zb - za, rb - ra
        seg_len = math.sqrt((bx - ax) ** 2 + (by - ay) ** 2)
        for c in range(c0, c1 + 1):
            a = (c + 0.5 - cxp) / f
            den = ez * a - er
            if abs(den) < 1e-12:
                continue
            t = (ra - za * a) / den
            if t < 0.0 or t > 1.0:
                continue
            s = za + t * ez
            if s < NEAR:
                continue
            _insert_hit(c, s, t * seg_len, k, hs, hu, hp, hn)

    # 2. cylinders: nearest root of the ray-circle quadratic per column
    for j in range(circ.shape[0]):
        ox, oy, rad = circ[j, 0], circ[j, 1], circ[j, 2]
        zc = (ox - x) * fx + (oy - y) * fy
        rc = (ox - x) * rx + (oy - y) * ry
        if zc + rad < NEAR:
            continue
        if zc - rad > NEAR:
            zlo, zhi = zc - rad, zc + rad
            amin = min((rc - rad) / zlo, (rc - rad) / zhi)
            amax = max((rc + rad) / zlo, (rc + rad) / zhi)
            c0 = max(0, int(math.floor(cxp + f * amin)) - 1)
            c1 = min(W - 1, int(math.ceil(cxp + f * amax)) + 1)
        else:
            c0, c1 = 0, W - 1
        cc = zc * zc + rc * rc - rad * rad
        for c in range(c0, c1 + 1):
            a = (c + 0.5 - cxp) / f
            qa = 1.0 + a * a
            qb = zc + a * rc
            disc = qb * qb - qa * cc
            if disc < 0.0:
                continue
            s = (qb - math.sqrt(disc)) / qa
            if s < NEAR:
                continue
            hx = x + s * (fx + a * rx) - ox
            hy = y + s * (fy + a * ry) - oy
            _insert_hit(c, s, (math.atan2(hy, hx) + math.pi) * rad, nseg + j, hs, hu, hp, hn)

    # 3. paint each column
    for c in range(W):
        a = (c + 0.5 - cxp) / f
        dx, dy = fx + a * rx, fy + a * ry
        n = hn[c]
        for i in range(1, n):  # insertion sort by depth
            s0, u0, p0 = hs[c, i], hu[c, i], hp[c, i]
            j = i - 1
            while j >= 0 and hs[c, j] > s0:
                hs[c, j + 1], hu[c, j + 1], hp[c, j + 1] = hs[c, j], hu[c, j], hp[c, j]
                j -= 1
            hs[c, j + 1], hu[c, j + 1], hp[c, j + 1] = s0, u0, p0
        last = n - 1  # the first full-height hit hides everything behind it
        for i in range(n):
            p = hp[c, i]
            h = seg_h[p] if p < nseg else circ[p - nseg, 3]
            if h >= wall_h - 1e-6:
                last = i
                break
        # background: floor and ceiling, skipping rows the opaque hit will cover
        r_top, r_bot = H, -1
        if last >= 0 and last < n:
            p = hp[c, last]
            h = seg_h[p] if p < nseg else circ[p - nseg, 3]
            if h >= wall_h - 1e-6:
                s = hs[c, last]
                r_top = int(math.ceil(cyp - f * (h - cam_h) / s - 0.5))
                r_bot = int(math.ceil(cyp + f * cam_h / s - 0.5)) - 1
        fr, fg, fb = fog_color[0], fog_color[1], fog_color[2]
        for row in range(H):
            if r_top <= row <= r_bot:
                continue
            if floor_z[row] < 1e30:
                z = floor_z[row]
                ix = int((x + z * dx - fx0) * f_ppm)
                iy = int((y + z * dy - fy0) * f_ppm)
                g = floor_fog[row]
                if 0 <= ix < floor_img.shape[1] and 0 <= iy < floor_img.shape[0]:
                    cr, cg, cb = floor_img[iy, ix, 0], floor_img[iy, ix, 1], floor_img[iy, ix, 2]
                else:
                    cr, cg, cb = 40, 40, 40
            else:
                z = ceil_z[row]
                g = ceil_fog[row]
                if ceil_mat >= 0:
                    iu = int((x + z * dx) * tex_ppm) % T
                    iv = int((y + z * dy) * tex_ppm) % T
                    cr, cg, cb = tex[ceil_mat, iv, iu, 0], tex[ceil_mat, iv, iu, 1], tex[ceil_mat, iv, iu, 2]
                else:
                    cr, cg, cb = 200, 200, 200
            out[row, c, 0] = int(cr * (1.0 - g) + fr * g)
            out[row, c, 1] = int(cg * (1.0 - g) + fg * g)
            out[row, c, 2] = int(cb * (1.0 - g) + fb * g)
        # primitives, back to front
        for i in range(min(last, n - 1), -1, -1):
            s, u, p = hs[c, i], hu[c, i], hp[c, i]
            if p < nseg:
                h, mat, shade = seg_h[p], seg_mat[p], seg_shade[p]
            else:
                q = p - nseg
                h, mat = circ[q, 3], circ_mat[q]
                # normal of the cylinder at the hit, lit like the faces
                hx = x + s * dx - circ[q, 0]
                hy = y + s * dy - circ[q, 1]
                nrm = math.sqrt(hx * hx + hy * hy) + 1e-12
                shade = 0.72 + 0.28 * abs((hx * lx + hy * ly) / nrm)
            g = 1.0 - math.exp(-fog_k * s)
            k_tex = shade * (1.0 - g)
            r0 = max(0, int(math.ceil(cyp - f * (h - cam_h) / s - 0.5)))
            r1 = min(H - 1, int(math.ceil(cyp + f * cam_h / s - 0.5)) - 1)
            iu = int(u * tex_ppm) % T
            for row in range(r0, r1 + 1):
                v = cam_h + (cyp - row - 0.5) * s / f
                iv = int(v * tex_ppm) % T
                out[row, c, 0] = int(tex[mat, iv, iu, 0] * k_tex + fr * g)
                out[row, c, 1] = int(tex[mat, iv, iu, 1] * k_tex + fg * g)
                out[row, c, 2] = int(tex[mat, iv, iu, 2] * k_tex + fb * g)


@numba.njit(cache=True, parallel=True)
def _render_many(out, poses, which, binning, graded, contrast, gain, f, cam_h, wall_h, segs,
                 seg_h, seg_mat, seg_onesided, seg_shade, circ, circ_mat, tex, tex_ppm, ceil_mat,
                 floor_img, fx0, fy0, f_ppm, floor_z, floor_fog, ceil_z, ceil_fog, fog_k,
                 fog_color, lx, ly):
    H, W = out.shape[1] * binning, out.shape[2] * binning
    for j in numba.prange(which.shape[0]):
        i = which[j]
        hs = np.empty((W, MAX_HITS))  # each robot its own column buffers: threads share none
        hu = np.empty((W, MAX_HITS))
        hp = np.empty((W, MAX_HITS), dtype=np.int64)
        hn = np.empty(W, dtype=np.int64)
        full = out[i] if binning == 1 else np.empty((H, W, 3), dtype=np.uint8)
        _render(full, poses[i, 0], poses[i, 1], poses[i, 2], f, cam_h, wall_h, segs, seg_h,
                seg_mat, seg_onesided, seg_shade, circ, circ_mat, tex, tex_ppm, ceil_mat,
                floor_img, fx0, fy0, f_ppm, floor_z, floor_fog, ceil_z, ceil_fog, fog_k,
                fog_color, lx, ly, hs, hu, hp, hn)
        if graded:
            _grade_pixels(full, contrast, gain)
        if binning == 2:
            _bin2(full, out[i])
