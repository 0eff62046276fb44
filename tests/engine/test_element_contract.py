"""The element contract: an element (of a domain the engine has never seen) that draws,
prints itself as SPICE and maps to an analogue only by overriding the hooks declared on
:class:`pbc_bond.element.Element`; the one copy operation; the law vocabulary."""
import inspect

import casadi as cs
import numpy as np
import pytest

from pbc_bond import BondGraph, BondGraphError, simulate
from pbc_bond.analogue import analogue
from pbc_bond.components.generic import One, R, Se, Zero
from pbc_bond.domains import ELECTRICAL, Domain
from pbc_bond.draw import draw, element_label
from pbc_bond.element import EFFORT_OUT, POSITIVE, Element, Family, LawContext, Parameter, Port, Role
from pbc_bond.spice import netlist

#: a domain no engine module knows (power e * f, but not the engine's own product function)
ACOUSTIC = Domain("acoustic", ("sound_pressure",), ("volume_velocity",), ("Pa",), ("m^3/s",),
                  lambda e, f: e * f)


class _AcousticOnePort(Element):
    """A one-port whose domain is chosen at construction (and moved by analogues)."""

    DOMAIN_ATTRIBUTES = ("domain",)

    def __init__(self, name, domain=ACOUSTIC, **params):
        self.domain = domain
        super().__init__(name, **params)

    def port_list(self):
        return [Port("p", self.domain)]


class Cavity(_AcousticOnePort):
    """A toy acoustic compliance ``e = q / k`` that overrides only declared hooks."""

    kind = "cavity"
    role = Role.STORAGE
    PARAMS = (Parameter("k", 1.0, "m^3/Pa", POSITIVE, "compliance"),
              Parameter("q0", 0.0, "m^3", doc="initial volume displacement"))
    max_step_hint = 0.25

    def preferred_causality(self):
        return {"p": EFFORT_OUT}

    def law(self, ctx):
        q = ctx.state("q", ctx.param("q0"), nominal=1.0)
        ctx.der("q", ctx.f("p"))
        ctx.set_e("p", q / ctx.param("k"))
        ctx.energy(q**2 / (2 * ctx.param("k")))

    def drawn_law(self):
        return None

    def spice(self, sp):
        a, b = sp.nodes("p")
        sp.card(f"C{sp.name} {a} {b} {sp.param('k'):.12g} IC={sp.param('q0') / sp.param('k'):.12g}")

    def spice_state(self, state, sp):
        return sp.param("k") * sp.e("p") if state == "q" else None


class Leak(_AcousticOnePort):
    """A toy modulated resistor ``f = g(t) e`` in whatever domain it is given."""

    kind = "leak"
    role = Role.DISSIPATOR
    PARAMS = (Parameter("g", 1.0, "m^3/(Pa s)", POSITIVE, "conductance"),)

    def fixed_causality(self):
        return {"p": "flow_out"}

    def law(self, ctx):
        ctx.set_f("p", ctx.param("g") * (1 + 0 * ctx.t) * ctx.e("p"))

    def drawn_law(self):
        return "g"

    def spice(self, sp):
        a, b = sp.nodes("p")
        sp.card(f"B{sp.name} {a} {b} I = {sp.print(sp.param('g') * sp.e('p'))}")


PAIR = Domain("pair", ("e1", "e2"), ("f1", "f2"), ("1", "1"), ("1", "1"), lambda e, f: cs.dot(e, f))


class PairSource(Element):
    """A toy two-component source whose analogue is a plain effort source."""

    kind = "pair source"
    role = Role.SOURCE
    PARAMS = (Parameter("e", 1.0, "Pa"),)

    def port_list(self):
        return [Port("p", PAIR)]

    def fixed_causality(self):
        return {"p": EFFORT_OUT}

    def law(self, ctx):
        ctx.set_e("p", cs.vertcat(ctx.param("e"), 0))

    def analogue_part(self, ctx):
        part = BondGraph(self.name)
        part.add(Se("Se", ACOUSTIC, e=self.value_of("e")))
        part.expose("Se.p", "p")
        return part, {}


class PairCavity(Cavity):
    """The toy compliance with a two-component port (its analogue: a Cavity)."""

    kind = "pair cavity"

    def port_list(self):
        return [Port("p", PAIR)]

    def law(self, ctx):
        q = ctx.state("q", ctx.param("q0"), nominal=1.0)
        ctx.der("q", ctx.f("p")[0])
        ctx.set_e("p", cs.vertcat(q / ctx.param("k"), 0))
        ctx.energy(q**2 / (2 * ctx.param("k")))

    def analogue_part(self, ctx):
        part = BondGraph(self.name)
        part.add(Cavity("C", k=self.value_of("k"), q0=self.value_of("q0")))
        part.expose("C.p", "p")
        return part, {}


def _graph():
    g = BondGraph("acoustic")
    g.add(Se("src", ACOUSTIC, e=2.0), R("r", ACOUSTIC, r=1.0), Zero("n", ACOUSTIC), Cavity("cav", k=0.5),
          Leak("leak", g=0.5), One("j", ACOUSTIC))
    g.connect("src", "j")
    g.connect("j", "r")
    g.connect("j", "n")
    g.connect("n", "cav")
    g.connect("n", "leak")
    return g


def test_a_new_domain_element_simulates_and_draws_by_its_hooks():
    g = _graph()
    res = simulate(g, 2.0, n_out=41, rtol=1e-10, atol=1e-12)
    # dq/dt = (2 - v)/1 - 0.5 v with v = q/0.5: q(t) = 2/3 (1 - exp(-3 t))
    assert np.allclose(res["cav.q"], 2 / 3 * (1 - np.exp(-3 * res.t)), atol=1e-8)
    assert res.ledger().relative_closure < 1e-6
    assert element_label(g, "cav") == "cavity:cav\nk=0.5 m^3/Pa\nq0=0 m^3"
    assert element_label(g, "leak").splitlines()[1] == "g=f(..)"
    d = draw(g, layout="networkx")
    assert set(d.positions) == set(g.elements) and len(d.strokes) == len(g.bonds)


def test_a_new_domain_element_prints_itself_as_spice():
    net = netlist(_graph())
    assert any(line.startswith("Ccav ") and "0.5" in line for line in net.text.splitlines())
    assert any(line.startswith("Bleak ") and " I = " in line for line in net.text.splitlines())


def test_a_new_domain_element_moves_to_an_analogue_by_its_domain_attributes():
    g = _graph()
    a = analogue(g, ELECTRICAL)
    assert all(p.domain is ELECTRICAL for el in a.elements.values() for p in el.port_list())
    assert g.elements["cav"].domain is ACOUSTIC  # the original is untouched
    r1 = simulate(g, 2.0, n_out=21, rtol=1e-10, atol=1e-12)
    r2 = simulate(a, 2.0, n_out=21, rtol=1e-10, atol=1e-12)
    assert np.allclose(r1["cav.q"], r2["cav.q"], atol=1e-12)


def test_multibond_elements_map_through_their_analogue_part():
    g = BondGraph("pairs")
    g.add(PairSource("src", e=1.0), PairCavity("cav", k=2.0))
    g.connect("src", "cav")
    a = analogue(g, ELECTRICAL)
    assert {type(el).__name__ for el in a.elements.values()} == {"Se", "Cavity"}
    assert "cav.C" in a.elements and a.elements["cav.C"].domain is ELECTRICAL


def test_an_element_without_an_analogue_part_and_multibond_ports_is_refused_by_name():
    class Plain(PairCavity):
        analogue_part = Element.analogue_part

    g = BondGraph("pairs")
    g.add(PairSource("src", e=1.0), Plain("plain", k=2.0))
    g.connect("src", "plain")
    with pytest.raises(BondGraphError, match="plain"):
        analogue(g, ELECTRICAL)


def test_an_element_without_a_spice_card_is_refused_by_name():
    class Mute(Cavity):
        spice = Element.spice

    g = BondGraph("mute")
    g.add(Se("src", ACOUSTIC, e=1.0), Mute("mute"))
    g.connect("src", "mute")
    with pytest.raises(BondGraphError, match="'mute' .*no SPICE equivalent"):
        netlist(g)


def test_max_step_hint_is_a_declared_hook():
    assert Element.max_step_hint is None and Cavity("c").max_step_hint == 0.25


def test_copy_renames_into_a_scope_and_owns_its_containers():
    j = Zero("j")
    j.grow_port()
    inner = j.copy(prefix="V2.")
    outer = inner.copy(prefix="cell.")
    assert (inner.name, inner.scope) == ("V2.j", ("V2.",))
    assert (outer.name, outer.scope) == ("cell.V2.j", ("cell.V2.", "cell."))
    outer.grow_port()
    assert list(j.ports) == ["p1"] and list(outer.ports) == ["p1", "p2"]
    c = Cavity("c", k=2.0)
    moved = c.copy(domain=ELECTRICAL, values={"k": 3.0})
    assert (moved.domain, moved.value_of("k"), c.domain, c.value_of("k")) == (ELECTRICAL, 3.0, ACOUSTIC, 2.0)
    assert moved.ports["p"].domain is ELECTRICAL and c.ports["p"].domain is ACOUSTIC


def _cell() -> BondGraph:
    """A compound: a cavity on a 0-junction, the junction's second port exposed."""
    sub = BondGraph("cell")
    sub.add(Cavity("cav"), Zero("n", ACOUSTIC))
    sub.connect("n", "cav")
    sub.expose(("n", sub.elements["n"].grow_port()), "port")
    return sub


def test_flattening_a_compound_sets_the_scope_its_laws_resolve_in():
    sub = _cell()
    g = BondGraph("top")
    g.add(sub)
    assert g.elements["cell.cav"].scope == ("cell.",)
    assert sub.elements["cav"].scope == ()


def test_kinds_and_roles_are_typed():
    from pbc_bond.components.generic import GY, TF
    assert Zero("z").family is Family.ZERO and One("o").family is Family.ONE
    assert TF("t").family is Family.TRANSFORMER and GY("g").family is Family.GYRATOR
    assert R("r").family is Family.OTHER and not R("r").family.is_junction and Zero("z").family.is_junction
    assert R("r").role is Role.DISSIPATOR and Role.DISSIPATOR == "dissipator"


def test_default_hooks_are_declared_with_neutral_answers():
    el = Leak("x")
    assert el.grow_port() is None and el.operating_point() is None and el.spice_wiring() is None
    assert Element.drawn_law(el) is None and Element.analogue_part(el, None) is None
    assert el.scope == () and Element.DOMAIN_ATTRIBUTES == ()


def test_law_context_lists_the_whole_vocabulary_the_engine_offers():
    from pbc_bond.equations.batching import BatchContext
    from pbc_bond.equations.context import ElementContext
    declared = {n for n in dir(LawContext) if not n.startswith("_")} | set(LawContext.__annotations__)
    offered = {n for n, v in inspect.getmembers(ElementContext) if not n.startswith("_") and callable(v)}
    offered.discard("commit")
    assert offered <= declared, offered - declared
    batched = {n for n, v in inspect.getmembers(BatchContext) if not n.startswith("_") and callable(v)}
    assert (batched - {"commit"}) <= declared


def test_engine_modules_probe_no_element_attributes():
    import ast
    import pathlib

    import pbc_bond
    root = pathlib.Path(pbc_bond.__file__).parent
    mine = ["element.py", "graph.py", "causality.py", "spice.py", "analogue.py", "draw.py", "result.py",
            "names.py", *[f"equations/{p.name}" for p in (root / "equations").glob("*.py")]]
    calls = []
    for rel in mine:
        tree = ast.parse((root / rel).read_text())
        calls += [f"{rel}:{n.lineno}" for n in ast.walk(tree)
                  if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id in ("getattr", "hasattr")]
    assert calls == []


def test_names_resolve_in_the_compound_scope_then_at_graph_level():
    from pbc_bond.names import RefKind, candidates, resolve
    sub = _cell()
    g = BondGraph("top")
    k = g.param("k_top", 2.0)
    g.add(sub, Se("src", ACOUSTIC, e=k))
    g.connect("src", "cell.port")
    scope = g.elements["cell.cav"].scope
    assert resolve(g, "t") == (RefKind.TIME, "t", "", "", "")
    assert resolve(g, "k_top", scope).kind is RefKind.GRAPH_PARAM
    assert resolve(g, "cav.k", scope) == (RefKind.ELEMENT_PARAM, "cell.cav.k", "cell.cav", "k", "")
    assert resolve(g, "cav.p.e", scope) == (RefKind.PORT, "cell.cav.p.e", "cell.cav", "p", "e")
    assert resolve(g, "cav.q", scope) == (RefKind.MEMBER, "cell.cav.q", "cell.cav", "q", "")
    # an exposed port of a compound, through its alias
    assert resolve(g, "cell.port.f") == (RefKind.PORT, "cell.port.f", "cell.n", "p2", "f")
    assert resolve(g, "nothing.q", scope).kind is RefKind.UNKNOWN
    # inside the scope first: "src.e" is no name in "cell.", so the graph's element parameter
    assert [h.name for h in candidates(g, "src.e", scope)] == ["src.e"]


def test_the_ledger_is_read_from_the_typed_specification():
    from pbc_bond.equations import LedgerRole, build_dae
    g = _graph()
    spec = build_dae(g).ledger_spec
    assert [(s.name, s.element) for s in spec.of(LedgerRole.SUPPLIED)] == [("src.supplied", "src")]
    assert {s.element for s in spec.of(LedgerRole.DISSIPATED)} == {"r", "leak"}
    assert [(s.name, s.element) for s in spec.of(LedgerRole.STORED)] == [("cav.E", "cav")]
    assert {s.element for s in spec.of(LedgerRole.CONSERVING_POWER)} == {"j", "n"}
    res = simulate(g, 1.0, n_out=11, rtol=1e-10, atol=1e-12)
    assert all(s.name in res for s in spec.series)
    led = res.ledger()
    assert led.supplied["src"] == pytest.approx(res["src.supplied"][-1])
    assert set(led.dissipated) == {"r", "leak"} and set(led.stored) == {"cav"}
