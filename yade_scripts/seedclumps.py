"""Seed clumps from a clump template (stdlib + yade + numpy only).

A template (docs/ARCHITECTURE.md) gives the spheres in the mesh's principal frame, origin at the mesh
centroid, plus the mesh's volume and principal moments. Each clump gets the *mesh's* mass
(density x mesh volume) and inertia, not the double-counted sum of its overlapping spheres.
"""
import json
import math
import os

import numpy as np



REQUIRED_TEMPLATE_FIELDS = ('name', 'method', 'density_kg_m3', 'mesh', 'spheres')
REQUIRED_MESH_FIELDS = ('volume_m3', 'principal_moments_kg_m2')


class TemplateError(ValueError):
    pass


def resolve(path):
    """Template paths are relative to the project root unless absolute."""
    if os.path.isabs(path) or os.path.exists(path):
        return path
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    return os.path.join(here, path)


def load_template(path):
    """Read and check a clump template; raise TemplateError naming the bad field."""
    path = resolve(path)
    try:
        with open(path) as f:
            t = json.load(f)
    except OSError as e:
        raise TemplateError('template: cannot read %s (%s)' % (path, e.strerror))
    except ValueError as e:
        raise TemplateError('template: %s is not valid JSON (%s)' % (path, e))
    for k in REQUIRED_TEMPLATE_FIELDS:
        if k not in t:
            raise TemplateError('%s: missing field in template %s' % (k, path))
    for k in REQUIRED_MESH_FIELDS:
        if k not in t['mesh']:
            raise TemplateError('mesh.%s: missing field in template %s' % (k, path))
    sph = np.asarray(t['spheres'], dtype=float)
    if sph.ndim != 2 or sph.shape[1] != 4 or len(sph) < 1:
        raise TemplateError('spheres: must be a list of at least one [x, y, z, r], in %s' % path)
    if not np.all(np.isfinite(sph)) or np.any(sph[:, 3] <= 0):
        raise TemplateError('spheres: radii must be > 0 and all values finite, in %s' % path)
    if not t['density_kg_m3'] > 0:
        raise TemplateError('density_kg_m3: must be > 0, got %r in %s' % (t['density_kg_m3'], path))
    if not t['mesh']['volume_m3'] > 0:
        raise TemplateError('mesh.volume_m3: must be > 0, got %r in %s' % (t['mesh']['volume_m3'], path))
    t['_spheres'] = sph
    t['_path'] = path
    return t


def random_orientation(rng):
    """Uniform random rotation (Shoemake's method) as a minieigen Quaternion."""
    from yade import Quaternion
    u1, u2, u3 = rng.random(3)
    a, b = math.sqrt(1 - u1), math.sqrt(u1)
    w, x = a * math.sin(2 * math.pi * u2), a * math.cos(2 * math.pi * u2)
    y, z = b * math.sin(2 * math.pi * u3), b * math.cos(2 * math.pi * u3)
    return Quaternion(w, x, y, z)


def rotation_matrix(q):
    """3x3 numpy rotation matrix of a minieigen Quaternion."""
    m = q.toRotationMatrix()
    return np.array([[m[i, j] for j in range(3)] for i in range(3)])


def seed_mass_props(template, scale=1.0, density=None):
    """Mass [kg] and principal moments [kg m^2] of the mesh at this size scale and density."""
    rho = template['density_kg_m3'] if density is None else density
    k = rho / template['density_kg_m3']
    mass = rho * template['mesh']['volume_m3'] * scale ** 3
    moments = np.asarray(template['mesh']['principal_moments_kg_m2'], float) * k * scale ** 5
    return mass, moments


#: what a clump's mass and inertia are: the seed mesh's (ours), or the sphere union's (EDEM's multi-sphere rule)
MASS_BASES = ('mesh', 'union')


def seed_mass(template, scale=1.0, density=None, basis='mesh'):
    """Nominal mass [kg] of one seed: density x mesh volume, or x the union volume of the template's spheres
    (Monte-Carlo volume of the template's fidelity report; YADE integrates the same union on a grid)."""
    if basis not in MASS_BASES:
        raise ValueError('mass_basis: must be one of %s, got %r' % (', '.join(MASS_BASES), basis))
    rho = template['density_kg_m3'] if density is None else density
    vol = template['mesh']['volume_m3'] if basis == 'mesh' else template['fidelity']['union_volume_m3']
    return rho * vol * scale ** 3


def add_seed(template, pos, ori, material, scale=1.0, density=None, discretization=10, color=None,
             mass_basis='mesh'):
    """Append one seed clump at ``pos`` with orientation ``ori``; return the clump id.

    mass_basis 'mesh': mass and inertia are set to the mesh's. YADE puts the clump frame on the principal
    axes of the sphere union; the mesh's inertia tensor is rotated into that frame and its diagonal used
    (the off-diagonal rest is tiny when the template follows the mesh; see fidelity report).
    mass_basis 'union' (EDEM's): YADE's own mass and inertia of the sphere union (the members' density,
    integrated on a grid of ``discretization`` cells per shortest side) are kept.
    """
    if mass_basis not in MASS_BASES:
        raise ValueError('mass_basis: must be one of %s, got %r' % (', '.join(MASS_BASES), mass_basis))
    from yade import O, Vector3, utils
    sph = template['_spheres']
    R = rotation_matrix(ori)
    p = np.array([pos[0], pos[1], pos[2]])
    kw = {'material': material}
    if color is not None:
        kw['color'] = color
    bodies = []
    for x, y, z, r in sph:
        c = p + scale * R.dot((x, y, z))
        bodies.append(utils.sphere(Vector3(*c), scale * r, **kw))
    cid, _ = O.bodies.appendClumped(bodies, discretization=discretization if len(sph) > 1 else 0)
    clump = O.bodies[cid]
    if mass_basis == 'union':
        return cid
    mass, moments = seed_mass_props(template, scale, density)
    I_world = R.dot(np.diag(moments)).dot(R.T)
    Rc = rotation_matrix(clump.state.ori)
    I_local = Rc.T.dot(I_world).dot(Rc)
    clump.state.mass = mass
    clump.state.inertia = Vector3(*np.diag(I_local))
    return cid


def set_angular_velocity(body, omega):
    """Give an aspherical body (clump) an angular velocity: NewtonIntegrator integrates angMom,
    so setting angVel alone is ignored."""
    from yade import Vector3
    q = body.state.ori
    I = body.state.inertia
    w_local = q.conjugate() * Vector3(*omega)
    body.state.angMom = q * Vector3(I[0] * w_local[0], I[1] * w_local[1], I[2] * w_local[2])
    body.state.angVel = Vector3(*omega)


def clump_ids():
    from yade import O
    return [b.id for b in O.bodies if b.isClump]
