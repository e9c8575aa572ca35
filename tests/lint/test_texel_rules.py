"""The texture rules over known counts: each fires above the tolerance and not at it, points at
its texture (or the other one when that is all there is), and says share, count and region."""

import numpy as np
import pytest

from pbrtool.lint.registry import RULES, Context
from pbrtool.lint.texel_rules import TEXEL_RULE_MASKS, TexelSubject
from pbrtool.lint.texels import MASKS, TexelCounts

POINTERS = {"baseColorTexture": "/b", "metallicRoughnessTexture": "/mr"}


def subject(flagged: dict, tolerance=0.01, pointers=POINTERS, shape=(10, 10)):
    masks = {name: np.zeros(shape, bool) for name in MASKS}
    for name, box in flagged.items():
        masks[name][box] = True
    return TexelSubject(TexelCounts(shape, shape[0] * shape[1], masks), pointers, tolerance, 0.045)


CASES = [  # rule, mask, its texture's pointer, words of the message, the fix
    ("PBR221", "dark", "/b", "are dielectric with a channel darker than 50 sRGB (strict)",
     "lift those texels to at least 50 sRGB, or mark them metal in the metallic texture"),
    ("PBR222", "bright", "/b", "are dielectric with a channel brighter than 240 sRGB",
     "lower those texels to at most 240 sRGB"),
    ("PBR223", "metal-dark", "/b", "are metal (metallic >= 0.5) with a luma below 170 sRGB",
     "use measured metal colors (170-255 sRGB), or metallic 0 where it is dirt or oxide"),
    ("PBR224", "transition", "/mr", "have metallic between 0.1 and 0.9 (neither metal nor not)",
     "paint metallic 0 or 1; in between only along the edges of rust or dirt"),
    ("PBR225", "smooth", "/mr", "have roughness below the desktop renderer's clamp 0.045",
     "raise roughness to at least 0.045 to see what the renderer shows"),
]


def hits(rule_id, s, context=None):
    return list(RULES[rule_id].check(s, context or Context()))


@pytest.mark.parametrize("rule_id, mask, pointer, says, fix", CASES)
def test_each_rule_fires_above_its_tolerance(rule_id, mask, pointer, says, fix):
    assert TEXEL_RULE_MASKS[rule_id] == mask
    (hit,) = hits(rule_id, subject({mask: (slice(2, 4), slice(5, 8))}))  # 6 of 100 texels
    assert hit.pointer == pointer
    assert hit.message.startswith("6.0 % of the covered texels (6 of 100) " + says)
    assert hit.message.endswith("more than the 1 % tolerance; worst region x 5-7, y 2-3 (6 texels)")
    assert hit.fix == fix
    assert hits(rule_id, subject({mask: (slice(2, 4), slice(5, 8))}, tolerance=0.06)) == []  # at it: quiet
    assert hits(rule_id, subject({})) == []


def test_one_texel_is_enough_when_nothing_is_tolerated():
    (hit,) = hits("PBR221", subject({"dark": (slice(9, 10), slice(0, 1))}, tolerance=0.0))
    assert "(1 of 100)" in hit.message and "x 0-0, y 9-9" in hit.message


def test_a_rule_points_at_the_texture_there_is():
    (hit,) = hits("PBR221", subject({"dark": (slice(0, 5), slice(0, 5))}, pointers={"metallicRoughnessTexture": "/mr"}))
    assert hit.pointer == "/mr"  # a constant base color, judged per texel of the metallic texture


def test_the_profile_and_target_are_in_the_words():
    s = subject({"dark": (slice(0, 5), slice(0, 5))})
    (hit,) = hits("PBR221", s, Context(profile="tolerant"))
    assert "darker than 30 sRGB (tolerant)" in hit.message and "at least 30 sRGB" in hit.fix
    s = TexelSubject(s.counts, POINTERS, 0.01, 0.089)
    s.counts.masks["smooth"][:5, :5] = True
    (hit,) = hits("PBR225", s, Context(target="mobile"))
    assert "the mobile renderer's clamp 0.089" in hit.message


def test_each_rule_picks_its_own_texture_whatever_the_order():
    reversed_pointers = {"metallicRoughnessTexture": "/mr", "baseColorTexture": "/b"}
    for rule_id, mask, pointer, _, _ in CASES:
        (hit,) = hits(rule_id, subject({mask: (slice(0, 5), slice(0, 5))}, pointers=reversed_pointers))
        assert hit.pointer == pointer, rule_id
