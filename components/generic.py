"""Generic bond-graph elements: sources, storages, resistors, transducers, junctions, fields.

Each element's law is written in the power-in convention for every port (see
:mod:`pbc_bond.element`).  Modulated forms (MSe, MSf, MR, MTF, MGY) take a ``modulus``: a
function of a look-up ``v(name)`` returning a casadi expression of any graph variable (a
state ``"elem.state"``, a port variable ``"elem.port.e"``/``".f"``, a parameter, ``"t"``).
Nonlinear constitutive laws are casadi expressions given as functions.
"""
from __future__ import annotations

import math
from typing import Callable

import casadi as cs

from pbc_bond.domains import GENERIC, Domain
from pbc_bond.element import (EFFORT_OUT, FLOW_OUT, NONZERO, POSITIVE, Element, Family, Modulus, Parameter,
                              Port, Role, exactly_one, paired, port)

POS = (0.0, math.inf)


class _OnePort(Element):
    DOMAIN_ATTRIBUTES = ("domain",)
    label_units = False  # (generic: units depend on the domain)

    def __init__(self, name: str, domain: Domain = GENERIC, **params) -> None:
        self.domain = domain
        super().__init__(name, **params)

    def port_list(self) -> list[Port]:
        return [port("p", self.domain)]


# ---------------------------------------------------------------------------- sources
class Se(_OnePort):
    """Effort source ``e = e0`` (or ``e = law(t, v)`` if ``law`` is given).

    Parameters
    ----------
    e : float
        Effort (SI).  Ignored if ``law`` is given.
    law : callable, optional
        ``law(v) -> SX`` of the look-up ``v`` (use ``v("t")`` for time): an MSe.

    Examples
    --------
    >>> from pbc_bond.components.generic import Se
    >>> from pbc_bond.domains import ELECTRICAL
    >>> v = Se("V", ELECTRICAL, e=12.0)                      # a 12 V source
    >>> [(p.name, p.domain.name) for p in v.port_list()], v.fixed_causality()
    ([('p', 'electrical')], {'p': 'effort_out'})
    """

    kind = "Se"
    role = Role.SOURCE
    PARAMS = (Parameter("e", 0.0, "{effort}", doc="imposed effort"),)

    def __init__(self, name: str, domain: Domain = GENERIC, law: Modulus | None = None, **params) -> None:
        self.modulus = law
        super().__init__(name, domain, **params)

    def fixed_causality(self):
        return {"p": EFFORT_OUT}

    def drawn_law(self):
        return "e" if self.modulus is not None else None

    def reflected(self, modulus, domain):
        """Seen through ``e1 = A e2``: the effort ``e/A`` (a force becomes a pressure)."""
        new = self.copy(domain=domain, values={"e": self.value_of("e") / modulus})
        if self.modulus is not None:
            new.modulus = lambda v: self.modulus(v) / modulus
        return new

    def batch_signature(self):
        return None if self.modulus is not None else ()

    def law(self, ctx):
        if self.modulus is not None:
            ctx.set_e("p", self.modulus(ctx.ref))
        else:
            ctx.set_e("p", ctx.param("e") * cs.DM.ones(self.domain.dim))

    def spice(self, sp):
        a, b = sp.nodes("p")
        if self.modulus is not None:
            sp.card(f"B{sp.name} {a} {b} V = {sp.print(self.modulus(sp.ref))}")
        else:
            sp.card(f"V{sp.name} {a} {b} {sp.param('e'):.12g}")


class Sf(_OnePort):
    """Flow source ``f_out = f0`` (flow delivered out of the source), or ``law(v)``: an MSf.

    Examples
    --------
    >>> from pbc_bond.components.generic import Sf
    >>> i = Sf("I", f=1e-3)                                  # a 1 mA (generic) flow source
    >>> i.fixed_causality(), i.value_of("f")
    ({'p': 'flow_out'}, 0.001)
    """

    kind = "Sf"
    role = Role.SOURCE
    PARAMS = (Parameter("f", 0.0, "{flow}", doc="imposed flow, out of the source"),)

    def __init__(self, name: str, domain: Domain = GENERIC, law: Modulus | None = None, **params) -> None:
        self.modulus = law
        super().__init__(name, domain, **params)

    def fixed_causality(self):
        return {"p": FLOW_OUT}

    def drawn_law(self):
        return "f" if self.modulus is not None else None

    def reflected(self, modulus, domain):
        """Seen through ``e1 = A e2``: the flow ``A f`` (a velocity becomes a volume flow)."""
        new = self.copy(domain=domain, values={"f": self.value_of("f") * modulus})
        if self.modulus is not None:
            new.modulus = lambda v: self.modulus(v) * modulus
        return new

    def batch_signature(self):
        return None if self.modulus is not None else ()

    def law(self, ctx):
        value = self.modulus(ctx.ref) if self.modulus is not None else ctx.param("f")
        ctx.set_f("p", -value)  # power-in convention: flow into the source is -delivered

    def spice(self, sp):
        a, b = sp.nodes("p")  # delivered out of a: SPICE I pushes current out of its n- node
        if self.modulus is not None:
            sp.card(f"B{sp.name} {b} {a} I = {sp.print(self.modulus(sp.ref))}")
        else:
            sp.card(f"I{sp.name} {b} {a} {sp.param('f'):.12g}")


def MSe(name: str, modulus: Modulus, domain: Domain = GENERIC) -> Se:
    """Modulated effort source."""
    return Se(name, domain, law=modulus)


def MSf(name: str, modulus: Modulus, domain: Domain = GENERIC) -> Sf:
    """Modulated flow source."""
    return Sf(name, domain, law=modulus)


# ---------------------------------------------------------------------------- storages
class C(_OnePort):
    """Capacitive storage: state q (displacement), ``e = q / c`` or a nonlinear ``law(q, el)``.

    Parameters
    ----------
    c : float
        Capacitance (linear law).
    q0 : float
        Initial displacement.
    law : callable, optional
        ``law(q, param) -> e`` nonlinear law (``param(name)`` gives this element's parameters);
        with ``energy(q, param)`` its stored energy.  Derivative causality is only possible
        with the linear law.

    Examples
    --------
    >>> from pbc_bond.components.generic import C
    >>> from pbc_bond.domains import ELECTRICAL
    >>> c = C("C", ELECTRICAL, c=1e-6, q0=1e-6)              # 1 uF charged to 1 V
    >>> c.preferred_causality(), c.value_of("q0") / c.value_of("c")
    ({'p': 'effort_out'}, 1.0)
    """

    kind = "C"
    role = Role.STORAGE
    PARAMS = (Parameter("c", 1.0, "{capacitance}", POSITIVE, "capacitance"),
              Parameter("q0", 0.0, "{displacement}", doc="initial displacement"))

    def __init__(self, name: str, domain: Domain = GENERIC, law=None, energy=None, **params) -> None:
        self.nl_law, self.nl_energy = law, energy
        if law is not None and energy is None:
            raise ValueError(f"C '{name}': a nonlinear law needs its stored-energy function too")
        super().__init__(name, domain, **params)

    def preferred_causality(self):
        return {"p": EFFORT_OUT}

    def accepts_derivative(self) -> bool:
        return self.nl_law is None

    def reflected(self, modulus, domain):
        """Seen through ``e1 = A e2``: ``c A^2``, displacement ``A q`` (a spring becomes a volume compliance)."""
        if self.nl_law is not None:
            return super().reflected(modulus, domain)
        return self.copy(domain=domain, values={"c": self.value_of("c") * modulus**2,
                                                 "q0": self.value_of("q0") * modulus})

    def batch_signature(self):
        return None if self.nl_law is not None else ()

    def law(self, ctx):
        c = ctx.param("c")
        if ctx.causality("p") == EFFORT_OUT:
            q = ctx.state("q", ctx.param("q0"), nominal=cs.fmax(cs.fabs(ctx.param("q0")), c))
            ctx.der("q", ctx.f("p"))
            if self.nl_law is not None:
                ctx.set_e("p", self.nl_law(q, ctx.param))
                ctx.energy(self.nl_energy(q, ctx.param))
            else:
                ctx.set_e("p", q / c)
                ctx.energy(q**2 / (2 * c))
        else:  # derivative causality: f = d(c e)/dt
            e = ctx.e("p")
            ctx.set_f_derivative("p", c * e)
            ctx.energy(c * e**2 / 2)

    def spice(self, sp):
        a, b = sp.nodes("p")
        c = sp.param("c")
        if self.nl_law is not None:
            # the charge on an integrator node, the law as a behavioural voltage source
            qn = f"q_{sp.name}"
            sp.card(f"B{sp.name}_q 0 {qn} I = I({sp.sense('p')})")
            sp.card(f"C{sp.name}_q {qn} 0 1 IC={sp.param('q0'):.12g}")
            sp.card(f"B{sp.name} {a} {b} V = {sp.print(self.nl_law(sp.node_voltage(qn), sp.param))}")
            return
        sp.card(f"C{sp.name} {a} {b} {c:.12g} IC={sp.param('q0') / c:.12g}")

    def spice_state(self, state, sp):
        if state != "q":
            return None
        if self.nl_law is not None:
            return sp.node_voltage(f"q_{sp.name}")
        return sp.param("c") * sp.e("p")


class I(_OnePort):
    """Inertive storage: state p (momentum), ``f = p / m``.

    Parameters
    ----------
    m : float
        Inertance (mass, inductance...).
    p0 : float
        Initial momentum.

    Examples
    --------
    >>> from pbc_bond.components.generic import I
    >>> from pbc_bond.domains import TRANSLATION
    >>> m = I("m", TRANSLATION, m=2.0)                       # a 2 kg inertia (state: momentum p)
    >>> m.preferred_causality()
    {'p': 'flow_out'}
    """

    kind = "I"
    role = Role.STORAGE
    PARAMS = (Parameter("m", 1.0, "{inertance}", POSITIVE, "inertance"),
              Parameter("p0", 0.0, "{momentum}", doc="initial momentum"))

    def preferred_causality(self):
        return {"p": FLOW_OUT}

    def accepts_derivative(self) -> bool:
        return True

    def reflected(self, modulus, domain):
        """Seen through ``e1 = A e2``: inertance ``m/A^2``, momentum ``p/A``."""
        return self.copy(domain=domain, values={"m": self.value_of("m") / modulus**2,
                                                 "p0": self.value_of("p0") / modulus})

    def batch_signature(self):
        return ()

    def law(self, ctx):
        m = ctx.param("m")
        if ctx.causality("p") == FLOW_OUT:
            p = ctx.state("p", ctx.param("p0"), nominal=cs.fmax(cs.fabs(ctx.param("p0")), m))
            ctx.der("p", ctx.e("p"))
            ctx.set_f("p", p / m)
            ctx.energy(p**2 / (2 * m))
        else:  # derivative causality: e = d(m f)/dt
            f = ctx.f("p")
            ctx.set_e_derivative("p", m * f)
            ctx.energy(m * f**2 / 2)

    def spice(self, sp):
        a, b = sp.nodes("p")
        m = sp.param("m")
        sp.card(f"L{sp.name} {a} {b} {m:.12g} IC={sp.param('p0') / m:.12g}")

    def spice_state(self, state, sp):
        return sp.param("m") * sp.f("p") if state == "p" else None


# ---------------------------------------------------------------------------- resistors
class R(_OnePort):
    """Resistor ``e = r f`` (linear), or a nonlinear law in either causality.

    Parameters
    ----------
    r : float
        Resistance (linear law).
    flow_law : callable, optional
        ``flow_law(e, v) -> f`` (admittance form; forces flow-out causality). ``v`` is the
        graph look-up, so the resistance may be modulated (an MR).
    effort_law : callable, optional
        ``effort_law(f, v) -> e`` (impedance form; forces effort-out causality).

    Examples
    --------
    >>> from pbc_bond.components.generic import R
    >>> from pbc_bond.domains import ELECTRICAL
    >>> r = R("R", ELECTRICAL, r=1e3)                        # linear: e = r f (either causality)
    >>> r.arbitrary_causality(), r.role.value
    ({'p': 'flow_out'}, 'dissipator')
    """

    kind = "R"
    role = Role.DISSIPATOR
    PARAMS = (Parameter("r", 1.0, "{resistance}", (0.0, math.inf), "resistance"),)

    def __init__(self, name: str, domain: Domain = GENERIC, flow_law=None, effort_law=None, **params) -> None:
        self.flow_law, self.effort_law = flow_law, effort_law
        super().__init__(name, domain, **params)

    def fixed_causality(self):
        if self.flow_law is not None and self.effort_law is None:
            return {"p": FLOW_OUT}
        if self.effort_law is not None and self.flow_law is None:
            return {"p": EFFORT_OUT}
        return {}

    def arbitrary_causality(self):
        return {"p": FLOW_OUT}

    def drawn_law(self):
        if self.flow_law is None and self.effort_law is None:
            return None
        return self.PARAMS[0].name if self.PARAMS else "*"

    def reflected(self, modulus, domain):
        """Seen through ``e1 = A e2``: ``r/A^2`` (a damper ``b`` becomes a flow resistance ``b/A^2``)."""
        if self.flow_law is not None or self.effort_law is not None:
            return super().reflected(modulus, domain)
        return self.copy(domain=domain, values={"r": self.value_of("r") / modulus**2})

    def batch_signature(self):
        return None if self.flow_law or self.effort_law else ()

    def law(self, ctx):
        if ctx.causality("p") == FLOW_OUT:
            law = self.flow_law or (lambda e, v: e / ctx.param("r", bounds=POSITIVE))  # (divides by r)
            ctx.set_f("p", law(ctx.e("p"), self._lookup(ctx)))
        else:
            law = self.effort_law or (lambda f, v: ctx.param("r") * f)
            ctx.set_e("p", law(ctx.f("p"), self._lookup(ctx)))

    def _lookup(self, ctx):
        return lambda name: ctx.param(name) if name in self.parameters else ctx.ref(name)

    def spice(self, sp):
        a, b = sp.nodes("p")
        look = self._lookup(sp)
        if self.flow_law is not None:
            sp.card(f"B{sp.name} {a} {b} I = {sp.print(self.flow_law(sp.e('p'), look))}")
        elif self.effort_law is not None:
            sp.card(f"B{sp.name} {a} {b} V = {sp.print(self.effort_law(sp.f('p'), look))}")
        else:
            sp.card(f"R{sp.name} {a} {b} {sp.param('r'):.12g}")


def MR(name: str, modulus: Modulus, domain: Domain = GENERIC) -> R:
    """Modulated linear resistor ``e = r(v) f``; ``modulus(v)`` gives the resistance."""
    return R(name, domain, effort_law=lambda f, v: modulus(v) * f)


# ---------------------------------------------------------------------------- two-ports
class _TwoPort(Element):
    DOMAIN_ATTRIBUTES = ("d1", "d2")
    label_units = False

    def __init__(self, name: str, domain1: Domain = GENERIC, domain2: Domain | None = None, **params) -> None:
        self.d1, self.d2 = domain1, domain2 or domain1
        super().__init__(name, **params)

    def port_list(self):
        return [port("p1", self.d1), port("p2", self.d2)]


class TF(_TwoPort):
    """Transformer ``e1 = m e2``, ``f2 = m f1`` (bond in at p1, out at p2).

    In the power-in convention used by laws: ``e1 = m e2`` and ``f2_in = -m f1_in``.
    ``modulus(v)`` makes it an MTF.

    Examples
    --------
    >>> from pbc_bond.components.generic import TF
    >>> from pbc_bond.domains import ROTATION
    >>> gear = TF("gear", ROTATION, ROTATION, m=10.0)        # modulus m: e1 = m e2, f2 = m f1
    >>> [p.name for p in gear.port_list()], gear.value_of("m")
    (['p1', 'p2'], 10.0)
    """

    kind = "TF"
    family = Family.TRANSFORMER
    PARAMS = (Parameter("m", 1.0, "{p1.effort}/{p2.effort}", NONZERO, "modulus: e1 = m e2"),)

    def __init__(self, name: str, domain1: Domain = GENERIC, domain2: Domain | None = None,
                 modulus: Modulus | None = None, **params) -> None:
        self.modulus = modulus
        super().__init__(name, domain1, domain2, **params)

    def propagate(self, assigned):
        return paired("p1", "p2", assigned, False, self.name)

    def drawn_law(self):
        return "m" if self.modulus is not None else None

    def constant_modulus(self):
        return self.value_of("m") if self.modulus is None else None

    def batch_signature(self):
        return None if self.modulus else ()

    def law(self, ctx):
        m = self.modulus(ctx.ref) if self.modulus else ctx.param("m")
        if ctx.causality("p1") == EFFORT_OUT:
            ctx.set_e("p1", m * ctx.e("p2"))
            ctx.set_f("p2", -m * ctx.f("p1"))
        else:
            ctx.set_e("p2", ctx.e("p1") / m)
            ctx.set_f("p1", -ctx.f("p2") / m)

    def spice(self, sp):
        """e1 = m e2 (E source at port 1), f2_in = -m f1_in (F source at port 2)."""
        if self.modulus is not None:
            raise NotImplementedError(f"MTF '{self.name}': modulated transformers have no SPICE card here")
        m = sp.param("m")
        (a1, b1), (a2, b2) = sp.nodes("p1"), sp.nodes("p2")
        sp.card(f"E{sp.name} {a1} {b1} {a2} {b2} {m:.12g}")
        sp.card(f"F{sp.name} {a2} {b2} {sp.sense('p1')} {-m:.12g}")


def MTF(name: str, modulus: Modulus, domain1: Domain = GENERIC, domain2: Domain | None = None) -> TF:
    """A modulated transformer: a :class:`TF` whose modulus is ``modulus(look)`` (a signal, a state)."""
    return TF(name, domain1, domain2, modulus=modulus)


class GY(_TwoPort):
    """Gyrator ``e1 = r f2``, ``e2 = r f1`` (bond in at p1, out at p2).

    Power-in convention: ``e1 = -r f2_in``, ``e2 = r f1_in``.  ``modulus(v)``: an MGY.

    Examples
    --------
    >>> from pbc_bond.components.generic import GY
    >>> from pbc_bond.domains import ELECTRICAL, ROTATION
    >>> emf = GY("emf", ELECTRICAL, ROTATION, r=0.05)        # a motor's torque constant, N m/A
    >>> [(p.name, p.domain.name) for p in emf.port_list()]
    [('p1', 'electrical'), ('p2', 'mechanical_rotation')]
    """

    kind = "GY"
    family = Family.GYRATOR
    PARAMS = (Parameter("r", 1.0, "{p1.effort}/{p2.flow}", NONZERO, "gyrator modulus: e1 = r f2"),)

    def __init__(self, name: str, domain1: Domain = GENERIC, domain2: Domain | None = None,
                 modulus: Modulus | None = None, **params) -> None:
        self.modulus = modulus
        super().__init__(name, domain1, domain2, **params)

    def propagate(self, assigned):
        return paired("p1", "p2", assigned, True, self.name)

    def drawn_law(self):
        return "r" if self.modulus is not None else None

    def constant_modulus(self):
        return self.value_of("r") if self.modulus is None else None

    def batch_signature(self):
        return None if self.modulus else ()

    def law(self, ctx):
        r = self.modulus(ctx.ref) if self.modulus else ctx.param("r")
        if ctx.causality("p1") == EFFORT_OUT:
            ctx.set_e("p1", -r * ctx.f("p2"))
            ctx.set_e("p2", r * ctx.f("p1"))
        else:
            ctx.set_f("p2", -ctx.e("p1") / r)
            ctx.set_f("p1", ctx.e("p2") / r)

    def spice(self, sp):
        """Admittance form f1_in = e2 / r, f2_in = -e1 / r (two G sources)."""
        if self.modulus is not None:
            raise NotImplementedError(f"MGY '{self.name}': modulated gyrators have no SPICE card here")
        r = sp.param("r")
        (a1, b1), (a2, b2) = sp.nodes("p1"), sp.nodes("p2")
        sp.card(f"G{sp.name}_1 {a1} {b1} {a2} {b2} {1 / r:.12g}")
        sp.card(f"G{sp.name}_2 {a2} {b2} {a1} {b1} {-1 / r:.12g}")


def MGY(name: str, modulus: Modulus, domain1: Domain = GENERIC, domain2: Domain | None = None) -> GY:
    """A modulated gyrator: a :class:`GY` whose modulus is ``modulus(look)``."""
    return GY(name, domain1, domain2, modulus=modulus)


# ---------------------------------------------------------------------------- junctions
class _Junction(Element):
    """A junction grows a port each time it is connected without a port name."""

    DOMAIN_ATTRIBUTES = ("domain",)

    def __init__(self, name: str, domain: Domain = GENERIC) -> None:
        self.domain = domain
        self._ports: list[str] = []
        super().__init__(name)

    def reflected(self, modulus, domain):
        """A junction keeps its structure in the other domain."""
        return self.copy(domain=domain)

    def grow_port(self) -> str:
        n = f"p{len(self._ports) + 1}"
        self._ports.append(n)
        self._port_added(port(n, self.domain))
        return n

    def port_list(self):
        return [port(p, self.domain) for p in self._ports]


class Zero(_Junction):
    """0-junction: common effort, flows (power-in) sum to zero.  Works on multibonds.

    Examples
    --------
    >>> from pbc_bond import BondGraph
    >>> from pbc_bond.components.generic import C, R, Zero
    >>> g = BondGraph().add(Zero("n"), C("C", c=1.0), R("R", r=1.0))
    >>> _ = g.connect("n", "C"); _ = g.connect("n", "R")     # a 0-junction grows a port per bond
    >>> [p.name for p in g.element("n").port_list()]
    ['p1', 'p2']
    """

    kind = "0"
    family = Family.ZERO

    def spice_wiring(self):
        return "parallel"

    def propagate(self, assigned):
        return exactly_one(self._ports, assigned, FLOW_OUT, self.name, "effort")

    def batch_signature(self):
        return ()

    def law(self, ctx):
        strong = next(p for p in self._ports if ctx.causality(p) == FLOW_OUT)
        e = ctx.e(strong)
        total = 0
        for p in self._ports:
            if p != strong:
                ctx.set_e(p, e)
                total = total + ctx.f(p)
        ctx.set_f(strong, -total)


class One(_Junction):
    """1-junction: common flow (bond direction), efforts (power-in) sum to zero.

    Examples
    --------
    >>> from pbc_bond import BondGraph
    >>> from pbc_bond.components.generic import I, One, Se
    >>> g = BondGraph().add(Se("F", e=1.0), One("j"), I("m", m=1.0))
    >>> _ = g.connect("F", "j"); _ = g.connect("j", "m")     # common flow; efforts sum to zero
    >>> len(g.element("j").port_list())
    2
    """

    kind = "1"
    family = Family.ONE

    def spice_wiring(self):
        return "series"

    def propagate(self, assigned):
        return exactly_one(self._ports, assigned, EFFORT_OUT, self.name, "flow")

    def batch_signature(self):
        return ()

    def law(self, ctx):
        strong = next(p for p in self._ports if ctx.causality(p) == EFFORT_OUT)
        # common flow in bond orientation: f_bond = sign * f_in
        signed = lambda sgn, x: x if sgn > 0 else -x  # cheaper than int * SX in casadi's wrapper
        f_common = signed(ctx.sign(strong), ctx.f(strong))
        total = 0
        for p in self._ports:
            if p != strong:
                ctx.set_f(p, signed(ctx.sign(p), f_common))
                total = total + signed(ctx.sign(p), ctx.e(p))
        ctx.set_e(strong, signed(-ctx.sign(strong), total))


# ---------------------------------------------------------------------------- fields
class _StorageField(Element):
    """Multiport storage field: states integrate the port inputs, outputs are the gradient of H."""

    role = Role.STORAGE
    _out = EFFORT_OUT  # causality of every port in integral form
    _prefix = "q"

    def __init__(self, name: str, ports, energy: Callable, x0, params: tuple[Parameter, ...] = (), **values):
        self._plist = [Port(n, d) for n, d in ports]
        self.H = energy
        self.x0 = list(x0)
        self.PARAMS = tuple(params)
        super().__init__(name, **values)

    def port_list(self):
        return self._plist

    def preferred_causality(self):
        return {p.name: self._out for p in self._plist}

    def law(self, ctx):
        xs = []
        for p, x0 in zip(self._plist, self.x0):
            if ctx.causality(p.name) != self._out:
                raise NotImplementedError(f"{self.kind} '{self.name}': port {p.name} in derivative causality")
            name = f"{self._prefix}_{p.name}"
            xs.append(ctx.state(name, x0, nominal=max(abs(x0), 1e-12) if x0 else 1.0))
            ctx.der(name, ctx.f(p.name) if self._out == EFFORT_OUT else ctx.e(p.name))
        x = cs.vertcat(*xs)
        H = self.H(x, ctx.param)
        grad = cs.gradient(H, x)
        for i, p in enumerate(self._plist):
            (ctx.set_e if self._out == EFFORT_OUT else ctx.set_f)(p.name, grad[i])
        ctx.energy(H)


class CField(_StorageField):
    """Multiport capacitive field ``e = dH/dq`` from an energy function ``H(q, param)``.

    Parameters
    ----------
    ports : list of (name, Domain)
    energy : callable
        ``energy(q: SX vector, param) -> SX`` stored energy; efforts are its gradient.
    x0 : sequence of float
        Initial displacements (states ``q_<port>``).
    """

    kind = "C-field"


class IField(_StorageField):
    """Multiport inertive field ``f = dH/dp`` from an energy function ``H(p, param)`` (states ``p_<port>``)."""

    kind = "I-field"
    _out = FLOW_OUT
    _prefix = "p"


class RField(Element):
    """Multiport resistive field in admittance form ``f = law(e, param)`` (all ports flow-out).

    The law must be passive (``e . f >= 0``) for the ledger to show a dissipation.
    """

    kind = "R-field"
    role = Role.DISSIPATOR

    def __init__(self, name: str, ports, law: Callable, params: tuple[Parameter, ...] = (), **values):
        self._plist = [Port(n, d) for n, d in ports]
        self.flaw = law
        self.PARAMS = tuple(params)
        super().__init__(name, **values)

    def port_list(self):
        return self._plist

    def fixed_causality(self):
        return {p.name: FLOW_OUT for p in self._plist}

    def law(self, ctx):
        e = cs.vertcat(*[ctx.e(p.name) for p in self._plist])
        f = self.flaw(e, ctx.param)
        for i, p in enumerate(self._plist):
            ctx.set_f(p.name, f[i])
