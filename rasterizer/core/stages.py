"""Separately compiled stages, called through a table of their entry addresses.

numba links the machine code of every jitted function a kernel calls into that kernel, then
optimizes and compiles the whole again - at every level of a call tree. The tile loop is such a
tree (raster, sample listing, interpolation, texture sampling, surface detail, four shaders,
resolve, encode, each with its vectorized loops): linked, its first compile took 70 s. Instead,
each big stage here is compiled on its own for one declared signature, and a kernel calls it
with `invoke(table, SLOT, (args, ...))`: the entry address comes from `table` (an int64 array
that `table_for()` fills at run time) and the call follows numba's own calling convention. Every
stage is compiled once, cached on its own, may be compiled by another process (the cold-start
helper), and compiling a caller costs only its own code. Stages are then called once per tile or
per block of samples, where an indirect call costs nothing measurable.

Safety: SLOT is a compile-time constant fixed in SLOT_NAMES (not by import order), and while the
caller is compiled `invoke` checks that the argument types are exactly the stage's declared
ones (a TypingError otherwise); table_for() compiles each stage for that same declared signature
and stores a tag (a hash of its name and types) beside each address, which the caller checks at
run time, so a stale or mismatched table raises RuntimeError rather than calling the wrong code.
A stage that raises (MemoryError) propagates to its caller.
"""
from rasterizer.core import env as _env  # noqa: F401

from dataclasses import dataclass

import numpy as np
from numba import types
from numba.core import cgutils
from numba.core.errors import TypingError
from numba.extending import intrinsic


@dataclass
class Stage:
    name: str                  # "module.function[/variant]" (compile-time reporting, locks)
    dispatcher: object
    argtypes: tuple            # numba types, exactly as callers pass them
    tag: int                   # a hash of name and types: the table entry's check
    key: tuple = ()            # (name, signature string) as jit records variants


# Every stage's slot and every family's number, fixed here: compiled (and cached) callers hold
# these numbers, so they must not depend on the order the declaring modules are imported in.
FAMILY_SIZES = {"setup._setup_faces": 2, "tile_shade.shade_material": 2, "tiles.render_tile": 32}
SLOT_NAMES = (
    ("raster.raster_tile", "raster.raster_tile/float", "tiles.list_samples",
     "tiles.list_samples/vis", "tiles.resolve_tile", "tiles.encode_tile",
     "tile_shade.interpolate_rows", "shade.sample_block", "shade.sample_block/u8",
     "shade.apply_normal_map", "shade.apply_normal_map/object", "shade.apply_bump",
     "shade.apply_bump/scaled", "shade.apply_bump/moves", "shade.apply_bump/scaled+moves",
     "shade.shade_normal", "tile_shade.shade_depth", "shade.shade_blinn_phong",
     "shade.shade_blinn_phong/diffuse", "lighting.shade_lights", "lighting.shade_lights/diffuse",
     "lighting.shade_lights/shadows", "lighting.shade_lights/diffuse+shadows", "oit.mask_tile",
     "oit.blend_tile", "pbr.shade_pbr", "pbr.shade_pbr/shadows")
    + tuple(f"{name}/{i}" for name, n in FAMILY_SIZES.items() for i in range(n))
    + ("aniso.sample_aniso_block", "area_light.shade_area", "area_light.shade_area/diffuse",
       "area_light.shade_area/soft", "area_light.shade_area/diffuse+soft",
       "area_pbr.shade_area_pbr", "area_pbr.shade_area_pbr/soft"))
STAGES: list = [None] * len(SLOT_NAMES)
FAMILIES: list = [None] * len(FAMILY_SIZES)   # [member slots]: chosen by argument types
FAMILY = 1 << 20               # invoke(tab, FAMILY + f, args): the member of family f matching args


def _tag(name, argtypes) -> int:
    import hashlib
    h = hashlib.sha256(f"{name}{argtypes}".encode()).digest()
    return int.from_bytes(h[:8], "little") >> 1


def declare(name, dispatcher, argtypes) -> int:
    """Register a stage (its name must be in SLOT_NAMES); -> its slot (a constant for invoke)."""
    slot = SLOT_NAMES.index(name)
    argtypes = tuple(argtypes)
    STAGES[slot] = Stage(name, dispatcher, argtypes, _tag(name, argtypes),
                         (name, str(argtypes)))
    return slot


def declare_family(name, dispatcher, variants) -> tuple:
    """Register the variants (argument type tuples) of one function as a family, whose member
    invoke picks by the argument types. -> (family key for invoke, [member slots])."""
    if len(variants) != FAMILY_SIZES[name]:
        raise ValueError(f"{name}: {len(variants)} variants, FAMILY_SIZES says "
                         f"{FAMILY_SIZES[name]}")
    members = [declare(f"{name}/{i}", dispatcher, v) for i, v in enumerate(variants)]
    f = list(FAMILY_SIZES).index(name)
    FAMILIES[f] = members
    return FAMILY + f, members


# numba types for declarations: C-contiguous, writable arrays
def array(dtype, ndim):
    return types.Array(dtype, ndim, "C")


I64, F32, F64, BOOL, NONE = types.int64, types.float32, types.float64, types.boolean, types.none
I8_1, U8_1, I32_1, I64_1 = (array(types.int8, 1), array(types.uint8, 1), array(types.int32, 1),
                            array(types.int64, 1))
F32_1, F64_1, B_1 = array(types.float32, 1), array(types.float64, 1), array(types.boolean, 1)
I32_2, I64_2, F32_2, F64_2 = (array(types.int32, 2), array(types.int64, 2),
                              array(types.float32, 2), array(types.float64, 2))
F32_3, U8_3 = array(types.float32, 3), array(types.uint8, 3)
I32_3, I64_3, F64_3, B_2 = (array(types.int32, 3), array(types.int64, 3), array(types.float64, 3),
                            array(types.boolean, 2))
F64_4 = array(types.float64, 4)
BOX = types.UniTuple(I64, 4)    # a tile's pixels (px0, py0, px1, py1), px1/py1 exclusive


def named_of(cls, *items):
    """The numba type of an instance of the NamedTuple class `cls` (a stage's named input or
    output) whose fields, in order, have the numba types `items`: what numba.typeof gives for
    such an instance (NamedUniTuple when every field has one type), as invoke's exact check
    needs. The class must be importable at module level: kernels with cache=True record it in
    their cache index."""
    if len(items) != len(cls._fields):
        raise TypeError(f"{cls.__name__}: {len(items)} types for {len(cls._fields)} fields")
    if all(t == items[0] for t in items):
        return types.NamedUniTuple(items[0], len(items), cls)
    return types.NamedTuple(items, cls)


@intrinsic(prefer_literal=True)
def invoke(typingctx, table, slot, args):
    """Call stage STAGES[slot] with the tuple `args` through the address table: table[2*slot]
    is its entry address, table[2*slot + 1] its tag, checked against the tag this caller was
    compiled with (a mismatch raises RuntimeError instead of calling the wrong code)."""
    if not isinstance(slot, types.IntegerLiteral):
        return None
    k = slot.literal_value
    if not isinstance(args, types.BaseTuple):
        raise TypingError(f"invoke: arguments must be a tuple, got {args}")
    got = tuple(types.unliteral(t) for t in args.types)
    if k >= FAMILY:
        match = [m for m in FAMILIES[k - FAMILY] if STAGES[m].argtypes == got]
        if not match:
            raise TypingError(f"invoke: no member of family {STAGES[FAMILIES[k - FAMILY][0]].name}"
                              f" takes {got}")
        k = match[0]
    if not 0 <= k < len(STAGES) or STAGES[k] is None:
        raise TypingError(f"invoke: stage slot {k} is not declared")
    st = STAGES[k]
    if got != st.argtypes:
        diff = [f"#{i}: {a} != {b}" for i, (a, b) in enumerate(zip(got, st.argtypes)) if a != b]
        raise TypingError(f"stage {st.name}: called with other argument types than declared "
                          f"({len(got)} vs {len(st.argtypes)} arguments; {'; '.join(diff[:4])})")
    sig = types.none(table, slot, args)

    def codegen(context, builder, signature, llargs):
        tab_t, _, args_t = signature.args
        tab = context.make_array(tab_t)(context, builder, llargs[0])

        def entry(i):
            return builder.load(cgutils.get_item_pointer(context, builder, tab_t, tab,
                                                         [context.get_constant(types.intp, i)]))
        bad = builder.icmp_signed("!=", entry(2 * k + 1), context.get_constant(types.int64, st.tag))
        with cgutils.if_unlikely(builder, bad):
            context.call_conv.return_user_exc(builder, RuntimeError,
                                              (f"stage table does not hold {st.name}",))
        fnty = context.call_conv.get_function_type(types.none, list(st.argtypes))
        fn = builder.inttoptr(entry(2 * k), fnty.as_pointer())
        vals = [context.cast(builder, builder.extract_value(llargs[2], i), t, st.argtypes[i])
                for i, t in enumerate(args_t.types)]
        status, _ = context.call_conv.call_function(builder, fn, types.none, list(st.argtypes),
                                                    vals)
        with cgutils.if_unlikely(builder, status.is_error):
            context.call_conv.return_status_propagate(builder, status)
        return context.get_dummy_value()

    return sig, codegen


_ADDRESS: dict = {}          # slot -> entry address
_TABLES: dict = {}           # tuple of slots -> address table


def address(slot) -> int:
    """Entry address of stage `slot`, compiled (or loaded from the cache) on first use."""
    a = _ADDRESS.get(slot)
    if a is None:
        from rasterizer.core.jit import compile_variant
        st = STAGES[slot]
        cres = compile_variant(st.name, st.dispatcher, st.argtypes, st.key)
        a = _ADDRESS[slot] = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
    return a


def table_for(slots) -> np.ndarray:
    """int64 table of (entry address, tag) pairs with the given stages filled in (others 0:
    never called; their tag check fails); the same
    array for the same stages. The stages count as used by the current frame (jit.used)."""
    from rasterizer.core import jit
    key = tuple(slots)
    tab = _TABLES.get(key)
    if tab is None:
        tab = np.zeros(2 * len(STAGES), np.int64)
        # stages a cold-start helper process compiles last: by then it should have them
        for s in sorted(key, key=lambda s: jit.deferred(STAGES[s].name)):
            tab[2 * s] = address(s)
            tab[2 * s + 1] = STAGES[s].tag
        _TABLES[key] = tab
    jit.mark_used([STAGES[s].key for s in key])
    return tab
