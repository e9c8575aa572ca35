"""Rules for assets: texture rules (a share of a material's covered texels breaking one of
Filament's rules, as pbrtool.lint.texels counts them, fires when it exceeds the texel tolerance:
`--texel-tolerance`, `texel-tolerance` in [tool.pbrtool.lint], default 1 %), and the glTF and
texture rules that pbrtool.lint.assets reports. Registered here, with no NumPy import, so that
every command knows them by id and name."""

from __future__ import annotations

from dataclasses import dataclass

from pbrtool.lint.registry import RULES, Context, Hit, rule, schema_rule
from pbrtool.lint.rules import DIELECTRIC_RANGE, METAL_MIN_LUMA

__all__ = ["TexelSubject", "TEXEL_RULE_MASKS", "ASSET_RULES", "METALLIC_NEAR"]

METALLIC_NEAR = 0.1  # metallic within this of 0 or 1 counts as a pure value


@dataclass(frozen=True)
class TexelSubject:
    """What the texel rules look at: the counts, the pointers of the textures, the tolerance."""

    counts: object  # pbrtool.lint.texels.TexelCounts
    pointers: dict  # "baseColorTexture" / "metallicRoughnessTexture" -> JSON pointer
    tolerance: float
    clamp: float


def _hit(subject: TexelSubject, mask: str, texture: str, what: str, fix: str):
    counts = subject.counts
    share = counts.share(mask)
    if share <= subject.tolerance or counts.count(mask) == 0:
        return
    x0, y0, x1, y1, there = counts.region(mask)
    pointer = subject.pointers.get(texture) or next(iter(subject.pointers.values()))
    yield Hit(
        pointer,
        f"{100 * share:.1f} % of the covered texels ({counts.count(mask):,} of {counts.covered:,}) {what}, more "
        f"than the {100 * subject.tolerance:g} % tolerance; worst region x {x0}-{x1}, y {y0}-{y1} "
        f"({there:,} texels)",
        fix,
    )


def texel_dark(subject: TexelSubject, context: Context):
    low = DIELECTRIC_RANGE[context.profile][0]
    yield from _hit(subject, "dark", "baseColorTexture",
                    f"are dielectric with a channel darker than {low} sRGB ({context.profile})",
                    f"lift those texels to at least {low} sRGB, or mark them metal in the metallic texture")


def texel_bright(subject: TexelSubject, context: Context):
    high = DIELECTRIC_RANGE[context.profile][1]
    yield from _hit(subject, "bright", "baseColorTexture", f"are dielectric with a channel brighter than {high} sRGB",
                    f"lower those texels to at most {high} sRGB")


def texel_metal_dark(subject: TexelSubject, context: Context):
    yield from _hit(subject, "metal-dark", "baseColorTexture",
                    f"are metal (metallic >= 0.5) with a luma below {METAL_MIN_LUMA} sRGB",
                    "use measured metal colors (170-255 sRGB), or metallic 0 where it is dirt or oxide")


def texel_transition(subject: TexelSubject, context: Context):
    yield from _hit(subject, "transition", "metallicRoughnessTexture",
                    f"have metallic between {METALLIC_NEAR:g} and {1 - METALLIC_NEAR:g} (neither metal nor not)",
                    "paint metallic 0 or 1; in between only along the edges of rust or dirt")


def texel_smooth(subject: TexelSubject, context: Context):
    yield from _hit(subject, "smooth", "metallicRoughnessTexture",
                    f"have roughness below the {context.target} renderer's clamp {subject.clamp}",
                    f"raise roughness to at least {subject.clamp} to see what the renderer shows")


TEXEL_RULE_MASKS = {"PBR221": "dark", "PBR222": "bright", "PBR223": "metal-dark", "PBR224": "transition",
                    "PBR225": "smooth"}

for _args, _check in (
    (("PBR221", "texel-dielectric-dark", "warning", "Dielectric texels darker than 50 sRGB (30 tolerant)."),
     texel_dark),
    (("PBR222", "texel-dielectric-bright", "warning", "Dielectric texels brighter than 240 sRGB."), texel_bright),
    (("PBR223", "texel-metal-dark", "warning", "Metal texels with luma below 170 sRGB."), texel_metal_dark),
    (("PBR224", "texel-metallic-transition", "warning", "Texels whose metallic is neither near 0 nor near 1."),
     texel_transition),
    (("PBR225", "texel-roughness-clamped", "info", "Texels with roughness below the renderer's clamp."),
     texel_smooth),
):
    rule(*_args, kind="texel")(_check)


def _not_a_material_check(material, context):
    return ()  # reported by pbrtool.lint.assets, never on a material alone


rule("PBR213", "unsupported-extension", "info", "A glTF material extension pbrtool's model does not have "
     "(transmission, volume, iridescence, anisotropy, ...): not checked.", kind="gltf")(_not_a_material_check)

ASSET_RULES = {
    "invalid-gltf": schema_rule("PBR107", "invalid-gltf", "A glTF file or material that cannot be read."),
    "unreadable-texture": schema_rule("PBR108", "unreadable-texture", "A texture that is missing or not an image."),
    "unsupported-extension": RULES["PBR213"],
}
