#!/usr/bin/env python3
"""Generates the shipped car models: assets/cars/<car>.glb (one per car) and assets/cars/wheel.glb.

Binary glTF 2.0 files, written with the standard library only. They are what the renderer
draws (render::model); the physics shape stays the car file's chassis boxes, so a model only
has to sit over them. Anyone may replace a file with a model of their own (docs/assets.md says
how the renderer reads material names). Run: python3 scripts/gen_car_models.py

Car frame, as in assets/cars/*.ron: metres, +z forward, +y up, +x left (glTF's own convention).
Each car's numbers below come from its .ron file: the chassis box (length, width, centre) and the
wheels (radius, axle positions); `centre_y` is a wheel's centre at rest:
mount y - suspension_length + (total mass * 9.81 / 4) / spring.

Material names carry the meaning (render::model::PartRole): paint (the player's colour), glass,
trim, chrome, rubber, light_front, light_rear; any other name is drawn in its base colour.
The wheel is a unit wheel (radius 1, width 1, axle along x) that the renderer scales per car.
"""
import json
import math
import os
import struct

OUT = os.path.join(os.path.dirname(__file__), "..", "assets", "cars")

# Base colours (linear RGB): what a glTF viewer shows; the renderer paints `paint` per player.
MATERIALS = {
    "paint": [0.55, 0.55, 0.55],
    "glass": [0.02, 0.03, 0.04],
    "trim": [0.02, 0.02, 0.02],
    "chrome": [0.6, 0.6, 0.62],
    "rubber": [0.012, 0.012, 0.012],
    "light_front": [1.0, 0.95, 0.8],
    "light_rear": [0.25, 0.0, 0.0],
    "plate": [0.85, 0.85, 0.8],
    "suit": [0.03, 0.04, 0.08],
    "disc": [0.08, 0.08, 0.08],
}


def sub(a, b):
    return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]


def add(a, b):
    return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]


def scale(a, s):
    return [a[0] * s, a[1] * s, a[2] * s]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def norm(a):
    n = math.sqrt(dot(a, a))
    return [0.0, 1.0, 0.0] if n < 1e-12 else scale(a, 1.0 / n)


class Part:
    """Triangles of one material: shared vertices (smooth) or per face (flat)."""

    def __init__(self):
        self.pos, self.nor, self.idx = [], [], []

    def vert(self, p, n):
        self.pos.append(list(p))
        self.nor.append(list(n))
        return len(self.pos) - 1

    def smooth(self, tris):
        """Adds triangles over shared vertices, each vertex's normal the mean of its faces'."""
        normals = [[0.0, 0.0, 0.0] for _ in self.pos]
        for a, b, c in tris:
            n = cross(sub(self.pos[b], self.pos[a]), sub(self.pos[c], self.pos[a]))
            for j in (a, b, c):
                normals[j] = add(normals[j], n)
            self.idx += [a, b, c]
        for j in {j for t in tris for j in t}:
            self.nor[j] = norm(normals[j])

    def flat(self, pts, outward=None):
        """A flat polygon (a fan), counterclockwise seen from outside; `outward` flips it so."""
        n = norm(cross(sub(pts[1], pts[0]), sub(pts[2], pts[0])))
        if outward is not None and dot(n, outward) < 0:
            pts = pts[::-1]
            n = scale(n, -1)
        base = [self.vert(p, n) for p in pts]
        for k in range(1, len(pts) - 1):
            self.idx += [base[0], base[k], base[k + 1]]


class Model:
    def __init__(self):
        self.parts = {}

    def part(self, material):
        return self.parts.setdefault(material, Part())

    def box(self, material, centre, size):
        c, h = centre, scale(size, 0.5)
        part = self.part(material)
        for axis in range(3):
            for sign in (-1, 1):
                n = [0.0, 0.0, 0.0]
                n[axis] = float(sign)
                u, v = [a for a in range(3) if a != axis]
                pts = []
                for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                    p = list(c)
                    p[axis] += sign * h[axis]
                    p[u] += du * h[u]
                    p[v] += dv * h[v]
                    pts.append(p)
                part.flat(pts, n)

    def cylinder(self, material, a, b, radius, segments=12):
        """A capped cylinder from a to b."""
        axis = norm(sub(b, a))
        side = norm(cross(axis, [0.0, 1.0, 0.0] if abs(axis[1]) < 0.9 else [1.0, 0.0, 0.0]))
        up = cross(side, axis)
        part = self.part(material)
        ring = []
        for k in range(segments):
            t = 2 * math.pi * k / segments
            ring.append(add(scale(side, math.cos(t) * radius), scale(up, math.sin(t) * radius)))
        for k in range(segments):
            r0, r1 = ring[k], ring[(k + 1) % segments]
            mid = norm(add(r0, r1))
            part.flat([add(a, r0), add(a, r1), add(b, r1), add(b, r0)], mid)
        part.flat([add(a, r) for r in ring], scale(axis, -1))
        part.flat([add(b, r) for r in ring], axis)

    def sphere(self, material, centre, radius, rings=8, segments=12):
        part = self.part(material)
        grid = []
        for i in range(rings + 1):
            phi = math.pi * i / rings
            row = []
            for k in range(segments):
                t = 2 * math.pi * k / segments
                n = [math.sin(phi) * math.cos(t), math.cos(phi), math.sin(phi) * math.sin(t)]
                row.append(part.vert(add(centre, scale(n, radius)), n))
            grid.append(row)
        for i in range(rings):
            for k in range(segments):
                a, b = grid[i][k], grid[i][(k + 1) % segments]
                c, d = grid[i + 1][(k + 1) % segments], grid[i + 1][k]
                quad(part, a, b, c, d, centre)

    def loft(self, material, rings, centres, caps=True):
        """Rings of equal point counts along a path: smooth sides, flat end caps."""
        part = self.part(material)
        grid = [[part.vert(p, [0, 1, 0]) for p in ring] for ring in rings]
        count = len(rings[0])
        tris = []
        for i in range(len(rings) - 1):
            for k in range(count):
                a, b = grid[i][k], grid[i][(k + 1) % count]
                c, d = grid[i + 1][(k + 1) % count], grid[i + 1][k]
                tris += [(a, b, c), (a, c, d)]
        # One consistent winding, chosen so that the widest ring's faces point away from its centre.
        wide = max(range(len(rings)), key=lambda i: sum(abs(p[0]) for p in rings[i]))
        probe = next(t for t in tris if t[0] in grid[wide] or t[2] in grid[wide])
        p = [part.pos[j] for j in probe]
        n = cross(sub(p[1], p[0]), sub(p[2], p[0]))
        if dot(n, sub(p[0], centres[wide])) < 0:
            tris = [(a, c, b) for a, b, c in tris]
        part.smooth(tris)
        if caps:
            direction = norm(sub(centres[-1], centres[0]))
            part.flat(rings[0], scale(direction, -1))
            part.flat(rings[-1], direction)


def quad(part, a, b, c, d, centre):
    pa = part.pos[a]
    n = cross(sub(part.pos[b], pa), sub(part.pos[c], pa))
    if dot(n, sub(pa, centre)) < 0:
        part.idx += [a, c, b, a, d, c]
    else:
        part.idx += [a, b, c, a, c, d]


def superellipse(half_width, bottom, top, z, points=24, exponent=5.0):
    yc, hh = (bottom + top) / 2, (top - bottom) / 2
    ring = []
    for k in range(points):
        t = 2 * math.pi * k / points
        c, s = math.cos(t), math.sin(t)
        x = half_width * math.copysign(abs(c) ** (2 / exponent), c)
        y = yc + hh * math.copysign(abs(s) ** (2 / exponent), s)
        ring.append([x, y, z])
    return ring


def profile(knots, z):
    """Piecewise linear through (z, value) knots sorted by z, smoothed between them."""
    if z <= knots[0][0]:
        return knots[0][1]
    for (z0, v0), (z1, v1) in zip(knots, knots[1:]):
        if z <= z1:
            t = (z - z0) / (z1 - z0)
            t = t * t * (3 - 2 * t)
            return v0 + (v1 - v0) * t
    return knots[-1][1]


def car_body(m, c):
    """A road car: lofted body with wheel arches, a cabin with windows, lights and trim."""
    length, width, zc = c["length"], c["width"], c["z"]
    zr, zf = zc - length / 2, zc + length / 2
    ground = c["centre_y"] - c["radius"]
    sill = ground + c["clearance"]
    arch = c["radius"] + 0.05

    def half_width(z):
        u = min(abs(z - zc) / (length / 2), 0.985)
        return width / 2 * (1 - u ** 4.5) ** (1 / 4.5)

    def bottom(z):
        y = sill
        for za in c["axles"]:
            d = z - za
            if abs(d) < arch:
                y = max(y, c["centre_y"] + math.sqrt(arch * arch - d * d) * 0.92)
        return y

    top_knots = [(zr, c["tail"]), (zr + 0.3, c["deck"]), (c["ws0"], c["bonnet"]), (zf - 0.35, c["nose"] + 0.06), (zf, c["nose"])]
    top_knots.sort()
    stations = [zr + (zf - zr) * (0.0075 + 0.985 * i / 39) for i in range(40)]
    rings, centres = [], []
    for z in stations:
        top = profile(top_knots, z)
        bot = min(bottom(z), top - 0.08)
        rings.append(superellipse(half_width(z), bot, top, z, 20))
        centres.append([0.0, (bot + top) / 2, z])
    m.loft("paint", rings, centres)

    # The cabin: glass sides and screens, a painted roof and pillars.
    ws0, ws1, rw1, rw0, roof = c["ws0"], c["ws1"], c["rw1"], c["rw0"], c["roof"]
    cabin = [rw0 + (ws0 - rw0) * i / 15 for i in range(16)]
    sections = []
    for z in cabin:
        base = profile(top_knots, z) - 0.03
        if z > ws1:
            y1 = base + 0.03 + (roof - base) * (ws0 - z) / (ws0 - ws1)
        elif z < rw1:
            y1 = base + 0.03 + (roof - base) * (z - rw0) / (rw1 - rw0)
        else:
            y1 = roof + 0.02 * math.sin(math.pi * (z - rw1) / (ws1 - rw1))
        bw = half_width(z) * 0.9
        tw = bw * c.get("tumblehome", 0.78)
        sections.append([[bw, base, z], [tw, y1, z], [-tw, y1, z], [-bw, base, z]])
    pillars = {0, len(cabin) - 2, (len(cabin) - 1) // 2 - 1 if c.get("b_pillar", True) else -1}
    for i in range(len(cabin) - 1):
        s0, s1 = sections[i], sections[i + 1]
        roof_span = rw1 <= cabin[i] and cabin[i + 1] <= ws1
        for k, (a, b) in enumerate(((0, 1), (1, 2), (2, 3))):
            material = "glass"
            if k == 1 and roof_span:
                material = "paint"
            if k != 1 and i in pillars:
                material = "paint"
            mid = [0.0, (s0[a][1] + s0[b][1]) / 2 - 0.2, (cabin[i] + cabin[i + 1]) / 2]
            quad_pts = [s0[a], s0[b], s1[b], s1[a]]
            outward = sub(scale(add(s0[a], s0[b]), 0.5), mid)
            m.part(material).flat(quad_pts, outward)

    # Lights, grille, bumpers, plates, sills, mirrors, exhaust.
    def front_at(x):
        return max(z for z in stations if half_width(z) >= abs(x) + 0.08)

    def rear_at(x):
        return min(z for z in stations if half_width(z) >= abs(x) + 0.08)

    for side in (1, -1):
        x = side * width * 0.31
        m.box("light_front", [x, c["nose"] - 0.06, front_at(x) + 0.005], [0.34, 0.08, 0.1])
        x = side * width * 0.34
        m.box("light_rear", [x, c["tail"] - 0.08, rear_at(x) - 0.005], [0.36, 0.09, 0.1])
        m.box("paint", [side * (half_width(ws0) * 0.9 + 0.07), profile(top_knots, ws0) + 0.08, ws0 - 0.12], [0.14, 0.09, 0.07])
        za, zb = min(c["axles"]) + arch + 0.02, max(c["axles"]) - arch - 0.02
        m.box("trim", [side * (half_width(zc) - 0.015), sill + 0.05, (za + zb) / 2], [0.05, 0.1, zb - za])
    m.box("trim", [0.0, c["nose"] - 0.14, front_at(0.0) + 0.01], [width * 0.36, 0.1, 0.06])
    m.box("trim", [0.0, sill + 0.07, zf - 0.05], [width * 0.72, 0.12, 0.14])
    m.box("trim", [0.0, sill + 0.07, zr + 0.05], [width * 0.72, 0.12, 0.14])
    m.box("plate", [0.0, sill + 0.2, rear_at(0.23) - 0.005], [0.46, 0.11, 0.02])
    m.box("plate", [0.0, sill + 0.2, front_at(0.23) + 0.005], [0.46, 0.1, 0.02])
    m.cylinder("chrome", [-width * 0.3, sill + 0.06, zr - 0.06], [-width * 0.3, sill + 0.06, zr + 0.25], 0.045)
    if c.get("wing"):
        wy = c["deck"] + c["wing"]
        m.box("trim", [0.0, wy, zr + 0.22], [width * 0.92, 0.035, 0.32])
        for side in (1, -1):
            m.box("trim", [side * width * 0.3, (wy + c["deck"]) / 2, zr + 0.25], [0.04, wy - c["deck"], 0.1])
    if c.get("spots"):
        for side in (1, -1):
            m.cylinder("light_front", [side * 0.22, c["nose"] + 0.02, zf - 0.12], [side * 0.22, c["nose"] + 0.02, zf - 0.05], 0.085)
    if c.get("mudflaps"):
        for side in (1, -1):
            for za in c["axles"]:
                m.box("trim", [side * (half_width(za) - 0.15), sill + 0.05, za - arch - 0.03], [0.24, 0.26, 0.015])


def kart_body(m, c):
    """A kart: tray, nose, side pods, seat, a driver in a helmet (the player's colour)."""
    g = c["centre_y"] - c["radius"]
    # The tray: a thin rounded plate.
    stations = [-0.88 + 1.76 * i / 23 for i in range(24)]
    rings = [superellipse(0.36 * (1 - min(abs(z) / 0.9, 0.97) ** 6) ** (1 / 6), g + 0.05, g + 0.08, z, 16, 3.0) for z in stations]
    m.loft("chrome", rings, [[0.0, g + 0.065, z] for z in stations])
    # The nose fairing and the side pods in the player's colour.
    nose = [0.62 + 0.36 * i / 11 for i in range(12)]
    rings = [superellipse(0.34 * (1 - ((z - 0.62) / 0.38) ** 3) ** 0.5 + 0.02, g + 0.07, g + 0.26 - 0.14 * (z - 0.62) / 0.36, z, 16, 3.0) for z in nose]
    m.loft("paint", rings, [[0.0, g + 0.15, z] for z in nose])
    for side in (1, -1):
        m.box("paint", [side * 0.44, g + 0.15, 0.02], [0.18, 0.14, 0.66])
    m.box("plate", [0.0, g + 0.2, 0.9], [0.2, 0.12, 0.03])
    # Bumpers: tubes across the back and front.
    m.cylinder("chrome", [0.52, g + 0.14, -0.9], [-0.52, g + 0.14, -0.9], 0.025)
    m.cylinder("chrome", [0.3, g + 0.1, 1.0], [-0.3, g + 0.1, 1.0], 0.02)
    # The engine beside the rear axle, the seat, the driver.
    m.box("chrome", [-0.3, g + 0.22, -0.45], [0.22, 0.2, 0.26])
    m.box("trim", [0.0, g + 0.24, -0.32], [0.4, 0.34, 0.34])
    m.box("suit", [0.0, g + 0.56, -0.26], [0.42, 0.42, 0.26])
    for side in (1, -1):
        m.cylinder("suit", [side * 0.19, g + 0.66, -0.22], [side * 0.16, g + 0.46, 0.12], 0.05)
        m.cylinder("suit", [side * 0.1, g + 0.3, -0.1], [side * 0.12, g + 0.2, 0.6], 0.06)
    m.sphere("paint", [0.0, g + 0.9, -0.24], 0.15)
    m.box("glass", [0.0, g + 0.9, -0.13], [0.2, 0.07, 0.06])
    # The steering wheel on its column.
    m.cylinder("trim", [0.0, g + 0.2, 0.5], [0.0, g + 0.46, 0.17], 0.015)
    m.cylinder("trim", [0.0, g + 0.47, 0.16], [0.0, g + 0.49, 0.14], 0.13)


def wheel(m):
    """A unit wheel (radius 1, width 1, axle x): a tyre with rounded shoulders, a rim with spokes."""
    segments = 16
    # The tyre's cross-section (x across the tread, r from the axle), outer contour only.
    contour = [(-0.5, 0.64), (-0.5, 0.86), (-0.46, 0.95), (-0.36, 1.0), (0.36, 1.0), (0.46, 0.95), (0.5, 0.86), (0.5, 0.64)]
    tyre = m.part("rubber")
    grid = []
    for x, r in contour:
        row = []
        for k in range(segments):
            t = 2 * math.pi * k / segments
            row.append(tyre.vert([x, r * math.cos(t), r * math.sin(t)], [0, 1, 0]))
        grid.append(row)
    tris = []
    for i in range(len(contour) - 1):
        for k in range(segments):
            a, b = grid[i][k], grid[i][(k + 1) % segments]
            c, d = grid[i + 1][(k + 1) % segments], grid[i + 1][k]
            # Outward is away from the tyre's own cross-section centre (x 0, r 0.82).
            t0 = tyre.pos[a]
            centre = [0.0, t0[1] / (math.hypot(t0[1], t0[2]) or 1) * 0.8, t0[2] / (math.hypot(t0[1], t0[2]) or 1) * 0.8]
            n = cross(sub(tyre.pos[b], t0), sub(tyre.pos[c], t0))
            tris += [(a, b, c), (a, c, d)] if dot(n, sub(t0, centre)) > 0 else [(a, c, b), (a, d, c)]
    tyre.smooth(tris)
    # The rim: a barrel inside the tyre, a dark disc behind the spokes, five spokes and a hub on each face.
    m.cylinder("disc", [-0.3, 0.0, 0.0], [0.3, 0.0, 0.0], 0.62, segments)
    for face in (1, -1):
        x = face * 0.42
        for s in range(5):
            t = 2 * math.pi * s / 5
            d = [0.0, math.cos(t), math.sin(t)]
            m.cylinder("chrome", [x, d[1] * 0.12, d[2] * 0.12], [x, d[1] * 0.62, d[2] * 0.62], 0.07, 4)
        m.cylinder("chrome", [face * 0.3, 0.0, 0.0], [face * 0.47, 0.0, 0.0], 0.16, 8)
        # The rim's lip, a ring of short boxes around the tyre's inner edge.
        for k in range(segments):
            t = 2 * math.pi * (k + 0.5) / segments
            m.box_ring("chrome", face * 0.505, t, 0.63, 2 * math.pi / segments)


def box_ring(self, material, x, t, r, span):
    """One segment of a thin ring in the plane x (a face of the rim's lip)."""
    part = self.part(material)
    a0, a1 = t - span / 2, t + span / 2
    inner, outer = r - 0.04, r + 0.02
    pts = [[x, inner * math.cos(a0), inner * math.sin(a0)], [x, outer * math.cos(a0), outer * math.sin(a0)],
           [x, outer * math.cos(a1), outer * math.sin(a1)], [x, inner * math.cos(a1), inner * math.sin(a1)]]
    part.flat(pts, [1.0 if x > 0 else -1.0, 0.0, 0.0])


Model.box_ring = box_ring

# Numbers from assets/cars/*.ron (see the module doc for centre_y); the rest is styling.
CARS = {
    "coupe": dict(length=4.3, width=1.8, z=0.0, radius=0.33, centre_y=0.165, axles=(1.35, -1.35), clearance=0.17,
                  nose=0.42, bonnet=0.66, deck=0.68, tail=0.62, ws0=0.55, ws1=-0.05, rw1=-0.75, rw0=-1.35, roof=1.07),
    "hatch": dict(length=3.8, width=1.7, z=0.0, radius=0.3, centre_y=0.19, axles=(1.2, -1.2), clearance=0.16,
                  nose=0.5, bonnet=0.72, deck=0.74, tail=0.72, ws0=0.75, ws1=0.1, rw1=-1.5, rw0=-1.82, roof=1.27,
                  tumblehome=0.84),
    "rally": dict(length=4.0, width=1.75, z=0.0, radius=0.33, centre_y=0.17, axles=(1.25, -1.25), clearance=0.2,
                  nose=0.5, bonnet=0.74, deck=0.76, tail=0.72, ws0=0.7, ws1=0.05, rw1=-1.05, rw0=-1.7, roof=1.3,
                  wing=0.18, spots=True, mudflaps=True),
    "gt": dict(length=4.7, width=1.95, z=0.0, radius=0.35, centre_y=0.2, axles=(1.45, -1.45), clearance=0.14,
               nose=0.38, bonnet=0.62, deck=0.66, tail=0.62, ws0=0.3, ws1=-0.3, rw1=-0.95, rw0=-1.7, roof=1.0,
               wing=0.22, tumblehome=0.72, b_pillar=False),
}
KART = dict(radius=0.14, centre_y=0.115)


def glb(model, name):
    """The model as binary glTF: one mesh, one primitive per material."""
    blob = bytearray()
    views, accessors, primitives, materials = [], [], [], []

    def view(data, target):
        while len(blob) % 4:
            blob.append(0)
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data), "target": target})
        blob.extend(data)
        return len(views) - 1

    for material in sorted(model.parts):
        part = model.parts[material]
        if not part.idx:
            continue
        pos = b"".join(struct.pack("<3f", *p) for p in part.pos)
        nor = b"".join(struct.pack("<3f", *n) for n in part.nor)
        idx = b"".join(struct.pack("<I", i) for i in part.idx)
        lo = [min(p[a] for p in part.pos) for a in range(3)]
        hi = [max(p[a] for p in part.pos) for a in range(3)]
        accessors.append({"bufferView": view(pos, 34962), "componentType": 5126, "count": len(part.pos), "type": "VEC3", "min": lo, "max": hi})
        accessors.append({"bufferView": view(nor, 34962), "componentType": 5126, "count": len(part.nor), "type": "VEC3"})
        accessors.append({"bufferView": view(idx, 34963), "componentType": 5125, "count": len(part.idx), "type": "SCALAR"})
        base = MATERIALS[material]
        materials.append({"name": material, "pbrMetallicRoughness": {"baseColorFactor": base + [1.0], "metallicFactor": 0.0, "roughnessFactor": 0.5}})
        primitives.append({"attributes": {"POSITION": len(accessors) - 3, "NORMAL": len(accessors) - 2}, "indices": len(accessors) - 1, "material": len(materials) - 1})
    doc = {
        "asset": {"version": "2.0", "generator": "lockrace scripts/gen_car_models.py"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": name, "mesh": 0}],
        "meshes": [{"name": name, "primitives": primitives}],
        "materials": materials,
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(blob)}],
    }
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    while len(blob) % 4:
        blob.append(0)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(blob), 0x004E4942) + bytes(blob)
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def write(name, model):
    path = os.path.join(OUT, f"{name}.glb")
    data = glb(model, name)
    with open(path, "wb") as f:
        f.write(data)
    triangles = sum(len(p.idx) // 3 for p in model.parts.values())
    print(f"{path}: {len(data)} bytes, {triangles} triangles, {len(model.parts)} materials")


def main():
    for name, spec in CARS.items():
        m = Model()
        car_body(m, spec)
        write(name, m)
    m = Model()
    kart_body(m, KART)
    write("kart", m)
    m = Model()
    wheel(m)
    write("wheel", m)


if __name__ == "__main__":
    main()
