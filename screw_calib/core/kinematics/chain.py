"""
Product-of-exponentials forward kinematics and Jacobians of an ``ArmModel``.

Every joint factor is affine in two scalar coefficients of the joint displacement ``dq``:

- revolute (unit ``w``, ``v = -w x q``, so ``w . v = 0``):
  ``exp([S] dq) = (I + [S]^2) + cos(dq) (-[S]^2) + sin(dq) [S]`` and
  ``Ad(exp([S] dq)) = (I + ad_S^2) + cos(dq) (-ad_S^2) + sin(dq) ad_S``;
- prismatic (``w = 0``, unit ``v``): ``exp([S] dq) = I + dq [S]``, ``Ad = I + dq ad_S``.

``KinematicChain`` precomputes those constant matrices once per model.

- Single pose: joints are grouped in threes; a group's product (and its adjoint and local
  Jacobian columns) is linear in the 27 products of its coefficients, which for revolute joints
  are themselves linear in 27 values ``cos(alpha . dq - phase)``. So FK is one cosine call of
  an affine function of ``q``, one vector-matrix product, and one 4x4 product per extra group.
- Batch: per joint one small GEMM ``W @ [P; aP; bP]`` in cache-sized chunks, kept small enough
  for OpenBLAS to stay single-threaded.

The module-level functions take an ``ArmModel`` and look its chain up in a small cache keyed on
the model's identity (models are immutable).
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.errors import ShapeError
from screw_calib.core.kinematics.lie import FloatArray, invert_transform, skew
from screw_calib.core.kinematics.model import ArmModel

#: Largest number of poses per chunk of the batched paths (keeps the working set in cache).
BATCH_CHUNK = 8192
#: OpenBLAS runs a GEMM on one thread when m * n * k is at most this (65536 * its default
#: GEMM_MULTITHREAD_THRESHOLD of 4). Threaded tiny GEMMs collapse on a busy machine (measured
#: 5x slower with the load average above the core count), so chunks stay below it.
BLAS_SINGLE_THREAD_MNK = 65536 * 4
#: Number of chains kept by ``chain_for``.
CHAIN_CACHE_SIZE = 64


def _trigonometric_basis() -> tuple[FloatArray, FloatArray, FloatArray]:
    """
    Product-to-sum map of three joints' coefficients ``[1, cos, sin]``.

    The 27 products ``c_x(t0) c_y(t1) c_z(t2)`` of ``c(t) = [1, cos t, sin t]`` are exactly
    linear combinations of the 27 features ``cos(alpha . t - phase)``, ``alpha`` in
    ``{-1, 0, 1}^3`` up to sign, ``phase`` 0 or pi/2 (so one cosine call gives them all).

    Returns
    -------
    alphas : numpy.ndarray, shape (27, 3)
        Angle combinations.
    phases : numpy.ndarray, shape (27,)
        Phases [rad].
    mixing : numpy.ndarray, shape (27, 27)
        ``products = features @ mixing``; entries are multiples of 1/4.

    """
    alphas = [(0, 0, 0)]
    phases = [0.0]
    for x in (-1, 0, 1):
        for y in (-1, 0, 1):
            for z in (-1, 0, 1):
                first = next((v for v in (x, y, z) if v != 0), 0)
                if first > 0:
                    alphas += [(x, y, z), (x, y, z)]
                    phases += [0.0, 0.5 * np.pi]
    alpha = np.array(alphas, dtype=float)
    phase = np.array(phases)
    angles = np.random.default_rng(0).uniform(-np.pi, np.pi, (200, 3))
    c = np.stack([np.ones_like(angles), np.cos(angles), np.sin(angles)], axis=2)
    products = (c[:, 0, :, None, None] * c[:, 1, None, :, None]
                * c[:, 2, None, None, :]).reshape(200, 27)
    features = np.cos(angles @ alpha.T - phase)
    mixing = np.round(np.linalg.lstsq(features, products, rcond=None)[0] * 4.0) / 4.0
    if np.abs(features @ mixing - products).max() > 1e-12:
        raise RuntimeError('product-to-sum basis: internal error, the map is not exact')
    return alpha, phase, mixing


_ALPHAS, _PHASES, _MIXING = _trigonometric_basis()


#: Attributes of ``KinematicChain`` that ``_build_single_pose_tables`` sets.
_SINGLE_POSE_TABLES = frozenset({
    '_projection', '_shift', '_prismatic_slots', '_groups', '_gather', '_table4', '_table6',
    '_feature_projection', '_feature_shift', '_folded4', '_folded6'})


class KinematicChain:
    """
    Precomputed forward kinematics and Jacobians of one ``ArmModel``.

    Build it once (or get it from ``chain_for``) and call it many times. Positions are joint
    positions as in the model (encoder values, chain order); the home offsets are subtracted
    here.

    Parameters
    ----------
    model : ArmModel
        The chain.

    Attributes
    ----------
    model : ArmModel
        The chain this object was built from.
    dof : int
        Number of joints ``n``.
    screws : numpy.ndarray, shape (n, 6)
        Unit screws ``[w; v]`` in the reference frame.
    home : numpy.ndarray, shape (n,)
        Home positions [rad or m].
    revolute : numpy.ndarray of bool, shape (n,)
        True for revolute joints.

    """

    def __init__(self, model: ArmModel) -> None:
        """Precompute the per-joint constant matrices."""
        if not isinstance(model, ArmModel):
            raise ShapeError(f'model: expected an ArmModel, got {type(model).__name__}')
        self.model = model
        self.dof = model.dof
        self.screws = model.screws
        self.home = model.home
        self.revolute = np.array([j.type == 'revolute' for j in model.joints])
        self.all_revolute = bool(self.revolute.all())
        self._one_pose = (self.dof,)
        n = self.dof
        # Transforms: factor_i = base4[i] + a_i * first4[i] + b_i * second4[i].
        # Adjoints:   Ad_i     = base6[i] + a_i * first6[i] + b_i * second6[i].
        # Revolute: a = cos(dq), b = sin(dq); prismatic: a = dq, b = 0.
        base4, first4, second4 = np.zeros((3, n, 4, 4))
        base6, first6, second6 = np.zeros((3, n, 6, 6))
        for i, screw in enumerate(self.screws):
            w, v = screw[:3], screw[3:]
            twist = np.zeros((4, 4))
            twist[:3, :3] = skew(w)
            twist[:3, 3] = v
            ad = np.zeros((6, 6))
            ad[:3, :3] = skew(w)
            ad[3:, 3:] = skew(w)
            ad[3:, :3] = skew(v)
            if self.revolute[i]:
                twist2 = twist @ twist
                ad2 = ad @ ad
                base4[i] = np.eye(4) + twist2
                first4[i] = -twist2
                second4[i] = twist
                base6[i] = np.eye(6) + ad2
                first6[i] = -ad2
                second6[i] = ad
            else:
                base4[i] = np.eye(4)
                first4[i] = twist
                base6[i] = np.eye(6)
                first6[i] = ad
        # The single-pose tables take half the build: made on first single-pose use
        # (``__getattr__``), since a chain for one batch of poses (a perturbed model of the
        # accuracy estimate's finite differences) never needs them.
        self._factor_bases = (base4, first4, second4, base6, first6, second6)
        # Batched path: per joint ``W = [B^T, F^T, G^T]`` (see ``_batched_product``); prismatic
        # joints have no ``G`` term and use the first two blocks only.
        self._weights4 = [self._weights(base4[i], first4[i], second4[i], self.revolute[i])
                          for i in range(n)]
        self._weights6 = [self._weights(base6[i], first6[i], second6[i], self.revolute[i])
                          for i in range(n)]

    def __getattr__(self, name: str) -> Any:
        """Build the single-pose tables on first access to one of them."""
        bases = self.__dict__.get('_factor_bases')
        if name not in _SINGLE_POSE_TABLES or bases is None:
            raise AttributeError(f'{type(self).__name__!r} object has no attribute {name!r}')
        self._build_single_pose_tables(*bases)
        return self.__dict__[name]

    def _build_single_pose_tables(self, base4: FloatArray, first4: FloatArray,
                                  second4: FloatArray, base6: FloatArray, first6: FloatArray,
                                  second6: FloatArray) -> None:
        """
        Tables of the single-pose path: joints in groups of three, each group linear in 27.

        With per-joint coefficients ``c_i = [1, a_i, b_i]`` and basis ``X_i = [B_i, F_i, G_i]``,
        a group's product ``E_j E_k E_l = sum c_jx c_ky c_lz X_jx X_ky X_lz`` is linear in the
        27 products of its coefficients, and so are its adjoint and its local Jacobian columns
        (``S_j``, ``Ad(E_j) S_k``, ``Ad(E_j E_k) S_l``), because every ``c_i0`` is exactly 1.
        One vector-matrix product then gives every group's factor at once. The chain is padded
        with identity joints to a multiple of three.

        """
        n = self.dof
        groups = -(-n // 3)
        padded = 3 * groups
        basis4 = np.zeros((padded, 3, 4, 4))
        basis6 = np.zeros((padded, 3, 6, 6))
        basis4[:, 0] = np.eye(4)
        basis6[:, 0] = np.eye(6)
        basis4[:n] = np.stack([base4, first4, second4], axis=1)
        basis6[:n] = np.stack([base6, first6, second6], axis=1)
        screws = np.zeros((padded, 6))
        screws[:n] = self.screws
        # Coefficients: cos(q @ projection - shift) = [1, cos(dq), cos(dq - pi/2) = sin(dq)];
        # prismatic joints take a = dq (the argument itself) and b unused (zero basis).
        projection = np.zeros((n, 3 * padded))
        shift = np.tile([0.0, 0.5 * np.pi, 0.5 * np.pi], padded)
        for i in range(n):
            projection[i, 3 * i + 1] = projection[i, 3 * i + 2] = 1.0
            shift[3 * i + 1] = self.home[i]
            shift[3 * i + 2] = self.home[i] + 0.5 * np.pi
        self._projection = projection
        self._shift = shift
        self._prismatic_slots = np.array([3 * i + 1 for i in range(n) if not self.revolute[i]],
                                         dtype=int)
        self._groups = groups
        # Gather indices of the 27 products per group: c[g, 0, x] * c[g, 1, y] * c[g, 2, z].
        x, y, z = np.unravel_index(np.arange(27), (3, 3, 3))
        offsets = 9 * np.repeat(np.arange(groups), 27)
        self._gather = (offsets + np.tile(x, groups), offsets + 3 + np.tile(y, groups),
                        offsets + 6 + np.tile(z, groups))
        table4 = np.zeros((27 * groups, 16 * groups))
        table6 = np.zeros((27 * groups, 54 * groups))
        for g in range(groups):
            j, k, m = 3 * g, 3 * g + 1, 3 * g + 2
            rows = slice(27 * g, 27 * g + 27)
            pose = np.einsum('xab,ybc,zcd->xyzad', basis4[j], basis4[k], basis4[m])
            table4[rows, 16 * g:16 * g + 16] = pose.reshape(27, 16)
            adjoint = np.einsum('xab,ybc,zcd->xyzad', basis6[j], basis6[k], basis6[m])
            table6[rows, 36 * g:36 * g + 36] = adjoint.reshape(27, 36)
            local = np.zeros((3, 3, 3, 6, 3))
            local[0, 0, 0, :, 0] = screws[j]
            local[:, 0, 0, :, 1] = basis6[j] @ screws[k]
            local[:, :, 0, :, 2] = np.einsum('xab,ybc,c->xya', basis6[j], basis6[k], screws[m])
            table6[rows, 36 * groups + 18 * g:36 * groups + 18 * g + 18] = local.reshape(27, 18)
        self._table4 = table4
        self._table6 = table6
        # All-revolute chains: fold the product-to-sum map into the tables, so that the
        # coefficients are one cosine of an affine function of q (see _trigonometric_basis).
        feature_projection = np.zeros((n, 27 * groups))
        feature_shift = np.tile(_PHASES, groups)
        padded_home = np.zeros(padded)
        padded_home[:n] = self.home
        for g in range(groups):
            columns = slice(27 * g, 27 * g + 27)
            for position in range(3):
                joint = 3 * g + position
                if joint < n:
                    feature_projection[joint, columns] = _ALPHAS[:, position]
            feature_shift[columns] += _ALPHAS @ padded_home[3 * g:3 * g + 3]
        self._feature_projection = feature_projection
        self._feature_shift = feature_shift
        mixing = np.kron(np.eye(groups), _MIXING)
        self._folded4 = mixing @ table4
        self._folded6 = mixing @ table6

    @staticmethod
    def _weights(base: FloatArray, first: FloatArray, second: FloatArray,
                 revolute: bool) -> FloatArray:
        """Contiguous ``[B^T, F^T, G^T]`` (revolute) or ``[B^T, F^T]`` (prismatic)."""
        blocks = [base.T, first.T, second.T] if revolute else [base.T, first.T]
        return np.ascontiguousarray(np.concatenate(blocks, axis=1))

    # ----------------------------------------------------------------------------------------
    # Validation

    def positions(self, positions: ArrayLike) -> FloatArray:
        """
        Validate joint positions.

        Parameters
        ----------
        positions : array_like, shape (n,) or (N, n)
            Joint positions [rad or m].

        Returns
        -------
        numpy.ndarray, shape (n,) or (N, n)
            Float64 positions.

        Raises
        ------
        ShapeError
            If the shape does not match the chain.

        """
        q = np.asarray(positions, dtype=np.float64)
        if q.ndim not in (1, 2) or q.shape[-1] != self.dof:
            raise ShapeError(f'positions: expected shape ({self.dof},) or (N, {self.dof}), '
                             f'got {q.shape}')
        return q

    # ----------------------------------------------------------------------------------------
    # Public API (validated, single or batched)

    def tip_pose(self, positions: ArrayLike) -> FloatArray:
        """
        Forward kinematics ``T(q)``: tip (IMU) pose in the reference frame.

        Parameters
        ----------
        positions : array_like, shape (n,) or (N, n)
            Joint positions [rad or m].

        Returns
        -------
        numpy.ndarray, shape (4, 4) or (N, 4, 4)
            Homogeneous transforms.

        """
        q = np.asarray(positions, dtype=np.float64)
        if q.shape == self._one_pose:           # fast path: no further checks needed
            return self._tip_pose_single(q)
        return self._tip_pose_batch(self.positions(q))

    def space_jacobian(self, positions: ArrayLike) -> FloatArray:
        """
        Space Jacobian ``J_s``; column i is ``Ad(e^[S_1]dq_1 ... e^[S_{i-1}]dq_{i-1}) S_i``.

        Parameters
        ----------
        positions : array_like, shape (n,) or (N, n)
            Joint positions [rad or m].

        Returns
        -------
        numpy.ndarray, shape (6, n) or (N, 6, n)
            Maps joint rates to the spatial twist ``[w_s; v_s]`` of the tip (reference frame).

        """
        q = np.asarray(positions, dtype=np.float64)
        if q.shape == self._one_pose:
            return self._space_jacobian_single(q)[0]
        return self._space_jacobian_batch(self.positions(q))

    def body_jacobian(self, positions: ArrayLike) -> FloatArray:
        """
        Body Jacobian ``J_b = Ad(T(q)^-1) J_s``: joint rates to the tip twist in the tip frame.

        Parameters
        ----------
        positions : array_like, shape (n,) or (N, n)
            Joint positions [rad or m].

        Returns
        -------
        numpy.ndarray, shape (6, n) or (N, 6, n)
            Body Jacobian.

        """
        q = self.positions(positions)
        if q.ndim == 1:
            jacobian, full = self._space_jacobian_single(q)
            return _inverse_adjoint_from_adjoint(full) @ jacobian
        pose = self._tip_pose_batch(q)
        return _inverse_adjoint_batch(pose) @ self._space_jacobian_batch(q)

    def pose_and_space_jacobian(self, positions: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """
        ``T(q)`` and ``J_s(q)`` of one pose from a single adjoint chain (used by IK).

        Parameters
        ----------
        positions : array_like, shape (n,)
            Joint positions [rad or m].

        Returns
        -------
        pose : numpy.ndarray, shape (4, 4)
            ``T(q)``.
        jacobian : numpy.ndarray, shape (6, n)
            ``J_s(q)``.

        """
        q = self.positions(positions)
        if q.ndim != 1:
            raise ShapeError(f'positions: expected shape ({self.dof},), got {q.shape}')
        jacobian, full = self._space_jacobian_single(q)
        return _transform_from_adjoint(full), jacobian

    # ----------------------------------------------------------------------------------------
    # Single pose

    def _group_coefficients(self, q: FloatArray) -> FloatArray:
        """Return the 27 coefficient products of every group of three joints, (27 * groups,)."""
        argument = q.dot(self._projection) - self._shift
        c = np.cos(argument)
        if self._prismatic_slots.size:
            c[self._prismatic_slots] = argument[self._prismatic_slots]
        products = c.take(self._gather[0])
        products *= c.take(self._gather[1])
        products *= c.take(self._gather[2])
        return products

    def _tip_pose_single(self, q: FloatArray) -> FloatArray:
        """``T(q)`` of one pose, shape (4, 4)."""
        if self.all_revolute:
            features = np.cos(q.dot(self._feature_projection) - self._feature_shift)
            factors = features.dot(self._folded4).reshape(self._groups, 4, 4)
        else:
            factors = self._group_coefficients(q).dot(self._table4).reshape(self._groups, 4, 4)
        pose = factors[0]
        for g in range(1, self._groups):
            pose = pose.dot(factors[g])
        return pose

    def _space_jacobian_single(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``J_s`` of one pose, shape (6, n), and ``Ad(T(q))``, shape (6, 6)."""
        groups = self._groups
        if self.all_revolute:
            features = np.cos(q.dot(self._feature_projection) - self._feature_shift)
            values = features.dot(self._folded6)
        else:
            values = self._group_coefficients(q).dot(self._table6)
        adjoints = values[:36 * groups].reshape(groups, 6, 6)
        local = values[36 * groups:].reshape(groups, 6, 3)
        if groups == 1:
            return local[0][:, :self.dof], adjoints[0]
        jacobian = np.empty((6, 3 * groups))
        jacobian[:, :3] = local[0]
        prefix = adjoints[0]
        for g in range(1, groups):
            jacobian[:, 3 * g:3 * g + 3] = prefix.dot(local[g])
            prefix = prefix.dot(adjoints[g])
        return jacobian[:, :self.dof], prefix

    # ----------------------------------------------------------------------------------------
    # Batched

    def _coefficient_arrays(self, dq: FloatArray, i: int) -> tuple[FloatArray, FloatArray | None]:
        """Coefficients ``(a, b)`` of joint ``i`` for a chunk of displacements."""
        if self.revolute[i]:
            return np.cos(dq[:, i]), np.sin(dq[:, i])
        return np.ascontiguousarray(dq[:, i]), None

    def _batched_product(self, dq: FloatArray, size: int, rows: int,
                         prefixes: FloatArray | None = None) -> FloatArray:
        """
        Products of all joint factors for a chunk of poses, column-major layout.

        The running product ``P`` (the first ``rows`` rows of ``size x size`` matrices) is
        stored as ``P[col, row, pose]``. One joint step ``P @ (B + a F + b G)`` is a single
        matrix product ``W @ [P; a P; b P]`` with the constant ``W = [B^T, F^T, G^T]``, written
        straight into the next buffer: two scaling passes and one small GEMM per joint.

        Parameters
        ----------
        dq : numpy.ndarray, shape (N, n)
            Joint displacements from home.
        size : int
            4 (transforms) or 6 (adjoints).
        rows : int
            Rows of the product kept (3 for transforms, the last row being ``[0, 0, 0, 1]``).
        prefixes : numpy.ndarray, shape (n, size, rows, N), optional
            If given, receives the product of the factors before each joint (identity first).

        Returns
        -------
        numpy.ndarray, shape (size, rows, N)
            The full product.

        """
        count = dq.shape[0]
        weights = self._weights4 if size == 4 else self._weights6
        current = np.empty((3 * size, rows * count))
        following = np.empty((3 * size, rows * count))
        current[:size].reshape(size, rows, count)[...] = np.eye(size)[:, :rows, None]
        for i in range(self.dof):
            product = current[:size].reshape(size, rows, count)
            if prefixes is not None:
                prefixes[i] = product
            a, b = self._coefficient_arrays(dq, i)
            np.multiply(product, a, out=current[size:2 * size].reshape(size, rows, count))
            if b is None:
                np.matmul(weights[i], current[:2 * size], out=following[:size])
            else:
                np.multiply(product, b, out=current[2 * size:].reshape(size, rows, count))
                np.matmul(weights[i], current, out=following[:size])
            current, following = following, current
        return current[:size].reshape(size, rows, count)

    def _chunk(self, size: int, rows: int) -> int:
        """Poses per chunk: small enough that OpenBLAS keeps the GEMM on one thread."""
        return int(min(BATCH_CHUNK, max(64, BLAS_SINGLE_THREAD_MNK // (3 * size * size * rows))))

    def _tip_pose_batch(self, q: FloatArray) -> FloatArray:
        """``T(q)`` of many poses, shape (N, 4, 4)."""
        count = q.shape[0]
        out = np.empty((count, 4, 4))
        out[:, 3, :3] = 0.0
        out[:, 3, 3] = 1.0
        dq = q - self.home
        chunk = self._chunk(4, 3)
        for start in range(0, count, chunk):
            stop = min(start + chunk, count)
            product = self._batched_product(dq[start:stop], 4, 3)
            out[start:stop, :3, :] = product.transpose(2, 1, 0)
        return out

    def _space_jacobian_batch(self, q: FloatArray) -> FloatArray:
        """``J_s`` of many poses, shape (N, 6, n)."""
        count, n = q.shape
        out = np.empty((count, 6, n))
        dq = q - self.home
        chunk = self._chunk(6, 6)
        for start in range(0, count, chunk):
            stop = min(start + chunk, count)
            prefixes = np.empty((n, 6, 6, stop - start))
            self._batched_product(dq[start:stop], 6, 6, prefixes=prefixes)
            for i in range(n):
                # column_i[row, pose] = sum_col prefix[col, row, pose] * S_i[col]
                column = np.tensordot(self.screws[i], prefixes[i], axes=(0, 0))
                out[start:stop, :, i] = column.T
        return out


def _transform_from_adjoint(adjoint: FloatArray) -> FloatArray:
    """Recover ``T`` from ``Ad_T = [[R, 0], [[p]x R, R]]``, shape (4, 4)."""
    rotation = adjoint[:3, :3]
    p_cross = adjoint[3:, :3] @ rotation.T
    out = np.eye(4)
    out[:3, :3] = rotation
    out[0, 3] = p_cross[2, 1]
    out[1, 3] = p_cross[0, 2]
    out[2, 3] = p_cross[1, 0]
    return out


def _inverse_adjoint_from_adjoint(adjoint: FloatArray) -> FloatArray:
    """``Ad_{T^-1} = [[R^T, 0], [([p]x R)^T, R^T]]`` from ``Ad_T``, shape (6, 6)."""
    out = np.zeros((6, 6))
    rotation_t = adjoint[:3, :3].T
    out[:3, :3] = rotation_t
    out[3:, 3:] = rotation_t
    out[3:, :3] = adjoint[3:, :3].T
    return out


def _inverse_adjoint_batch(pose: FloatArray) -> FloatArray:
    """``Ad_{T^-1}`` of many transforms, shape (N, 6, 6)."""
    inverse = invert_transform(pose)
    rotation = inverse[:, :3, :3]
    out = np.zeros(pose.shape[:-2] + (6, 6))
    out[:, :3, :3] = rotation
    out[:, 3:, 3:] = rotation
    out[:, 3:, :3] = skew(inverse[:, :3, 3]) @ rotation
    return out


_CHAINS: OrderedDict[int, tuple[ArmModel, KinematicChain]] = OrderedDict()


def chain_for(model: ArmModel) -> KinematicChain:
    """
    Return the (cached) ``KinematicChain`` of a model.

    Parameters
    ----------
    model : ArmModel
        The chain; models are immutable, so the cache is keyed on the object's identity.

    Returns
    -------
    KinematicChain
        Built on first use, then reused.

    """
    entry = _CHAINS.get(id(model))
    if entry is not None and entry[0] is model:
        return entry[1]
    chain = KinematicChain(model)
    _CHAINS[id(model)] = (model, chain)
    while len(_CHAINS) > CHAIN_CACHE_SIZE:
        _CHAINS.popitem(last=False)
    return chain


def tip_pose_from_joints(model: ArmModel, positions: ArrayLike) -> FloatArray:
    """
    Forward kinematics ``T(q)``: IMU (tip) pose in the reference frame.

    Parameters
    ----------
    model : ArmModel
        The chain.
    positions : array_like, shape (n,) or (N, n)
        Joint positions [rad or m], chain order.

    Returns
    -------
    numpy.ndarray, shape (4, 4) or (N, 4, 4)
        ``exp([S_1](q_1-h_1)) ... exp([S_n](q_n-h_n))``.

    """
    entry = _CHAINS.get(id(model))
    chain = entry[1] if entry is not None and entry[0] is model else chain_for(model)
    return chain.tip_pose(positions)


def space_jacobian(model: ArmModel, positions: ArrayLike) -> FloatArray:
    """
    Space Jacobian: column i is ``Ad(exp([S_1]dq_1) ... exp([S_{i-1}]dq_{i-1})) S_i``.

    Parameters
    ----------
    model : ArmModel
        The chain.
    positions : array_like, shape (n,) or (N, n)
        Joint positions.

    Returns
    -------
    numpy.ndarray, shape (6, n) or (N, 6, n)
        Maps joint rates to the spatial twist ``[w_s; v_s]`` of the tip in the reference frame.

    """
    entry = _CHAINS.get(id(model))
    chain = entry[1] if entry is not None and entry[0] is model else chain_for(model)
    return chain.space_jacobian(positions)


def body_jacobian(model: ArmModel, positions: ArrayLike) -> FloatArray:
    """
    Body Jacobian ``J_b = Ad(T(q)^-1) J_s``: joint rates to the tip twist in the tip frame.

    Parameters
    ----------
    model : ArmModel
        The chain.
    positions : array_like, shape (n,) or (N, n)
        Joint positions.

    Returns
    -------
    numpy.ndarray, shape (6, n) or (N, 6, n)
        Body Jacobian.

    """
    return chain_for(model).body_jacobian(positions)
