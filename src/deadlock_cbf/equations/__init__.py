"""The one definition of every equation, as small compiled functions for one agent and one sensed other.

Each function carries its equation number; the formulations (:mod:`deadlock_cbf.formulations`) compose them into
an agent's QP rows, and the batched simulator and the one-robot path call the same compositions
(:mod:`deadlock_cbf.kernel`).  Conventions: ``x`` (d,) one agent's position, ``d ∈ {2, 3}``, ``k`` the number of
rotation-rate components (1 in 2D, 3 in 3D); outputs are written into arrays passed in (compiled code allocates
nothing per neighbour).

* :mod:`.so`             rotations: O_d(v), the angle and axis of a rotation, Rodrigues' formula
* :mod:`.barrier`        the pairwise barrier h_ij (Eq. 3) and its rate ḣ_ij
* :mod:`.clf`            the task CLF V and the rotated CLF V_q (Eq. 11–12)
* :mod:`.collinearity`   Reis et al.'s measure D_ij (Eq. 14), ψ and h_D (Eq. 15), ∇h_D (Eq. 16)
* :mod:`.risk`           the risk terms (Eq. 17), the indicator ζ (Eq. 18), the responsibility W (Lemma 2)
* :mod:`.rows`           the row families of Eq. 7 / 20 and the cost
"""
