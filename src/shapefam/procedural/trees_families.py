"""The 34 tree families of the 2D trees rule set: structural presets the sliders modulate.

In the spirit of Photoshop's Filter > Render > Tree (34 base tree types), each family fixes the
*rules* (crown envelope after Weber & Penn 1995, branching levels and counts, angles, whether the
trunk runs to the top or forks, tropism, leaf shape and arrangement); the 20 continuous
parameters of :mod:`shapefam.procedural.trees` scale and bend within those rules.

Each family needs a signature a line drawing shows (tiers, weeping twigs, trunk mass, frond
shape...): leaf shape alone is a few pixels in a sketch, so families that differ only there
cannot be told apart, by the network or by a person drawing (rule set versions 3, 4 and 7).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

__all__ = ["Family", "FAMILIES", "FAMILY_NAMES", "ENVELOPES", "LEAF_SHAPES"]

ENVELOPES = ("conical", "spherical", "hemispherical", "cylindrical", "tapered_cylindrical", "flame",
             "inverse_conical", "tend_flame")
LEAF_SHAPES = ("none", "ellipse", "lanceolate", "lobed", "palmate", "fan", "needle", "scale",
               "blossom", "round", "ovate", "leaflet")


@dataclass(frozen=True)
class Family:
    """Structural rules of one tree family (lengths in scene units, angles in degrees).

    Attributes
    ----------
    envelope : str
        Crown shape (Weber & Penn shape ratio) that sets first-level branch lengths by height.
    levels : int
        Branching levels below the trunk (1-3).
    trunk_length, trunk_width : float
        Base trunk length and base width.
    start : float
        Fraction of the trunk where branching starts ("branches height").
    counts : tuple of int
        Children per branch at levels 1, 2, 3.
    angles : tuple of float
        Mean angle between child and parent at levels 1, 2, 3.
    ratios : tuple of float
        Child length / parent length at levels 1, 2, 3.
    curve : float
        Total bend of a branch along its length.
    tropism : float
        Tendency to turn up (> 0) or droop (< 0).
    split : float
        Tendency of branch tips to fork (dichotomous splitting).
    excurrent : bool
        The trunk runs to the top (conifers) instead of dissolving into leaders.
    leaders : int
        Decurrent trees: how many leaders the trunk forks into at its top.
    whorled : bool
        Level-1 branches come in left/right pairs at the same height (conifers, opposite leaves).
    crown_at_top : bool
        Level-1 branches only at the trunk's tip (palms).
    stems : int
        Stems from the ground (bush, bamboo).
    leaf : str
        One of :data:`LEAF_SHAPES`.
    leaf_size : float
    leaf_density : float
        Leaves per unit twig length per unit leaf size.
    leaf_levels : int
        How many of the deepest branch levels carry leaves; more than ``levels`` puts leaves on
        the crown part of the trunk too.
    aerial_roots : bool
        Thin roots hang from the first-level branches (banyan).
    gnarl : float
        Base irregularity of angles.
    fruit : str
        "none" or "coconut" (drawn as round shapes at the crown).
    weeping : bool
        Branches below the first level hang straight down (weeping willow).
    """

    envelope: str = "spherical"
    levels: int = 3
    trunk_length: float = 0.9
    trunk_width: float = 0.07
    start: float = 0.35
    counts: tuple = (7, 4, 3)
    angles: tuple = (45.0, 40.0, 40.0)
    ratios: tuple = (0.55, 0.5, 0.45)
    curve: float = 0.0
    tropism: float = 0.2
    split: float = 0.2
    excurrent: bool = False
    leaders: int = 2
    whorled: bool = False
    crown_at_top: bool = False
    stems: int = 1
    leaf: str = "ellipse"
    leaf_size: float = 0.05
    leaf_density: float = 1.0
    leaf_levels: int = 1
    aerial_roots: bool = False
    gnarl: float = 0.2
    fruit: str = "none"
    weeping: bool = False


_BROAD = Family()
_CONIFER = Family(envelope="conical", levels=2, trunk_length=1.6, trunk_width=0.055, start=0.12,
                  counts=(22, 6, 0), angles=(75.0, 45.0, 40.0), ratios=(0.3, 0.35, 0.3), curve=0.0,
                  tropism=-0.05, split=0.0, excurrent=True, whorled=True, leaf="needle",
                  leaf_size=0.045, leaf_density=2.2, leaf_levels=2, gnarl=0.08)
_PALM = Family(envelope="cylindrical", levels=1, trunk_length=1.45, trunk_width=0.05, start=1.0,
               counts=(11, 0, 0), angles=(70.0, 0.0, 0.0), ratios=(0.5, 0.0, 0.0), curve=-40.0,
               tropism=-0.9, split=0.0, excurrent=True, crown_at_top=True, leaf="leaflet",
               leaf_size=0.08, leaf_density=1.1, leaf_levels=1, gnarl=0.1)

FAMILIES: dict[str, Family] = {
    "oak": replace(_BROAD, envelope="hemispherical", trunk_length=0.6, trunk_width=0.18, start=0.45,
                   counts=(6, 5, 3), angles=(72.0, 50.0, 45.0), ratios=(0.95, 0.55, 0.45),
                   curve=10.0, tropism=0.05, split=0.35, leaders=3, leaf="lobed", leaf_size=0.05,
                   gnarl=0.45),
    "maple": replace(_BROAD, envelope="spherical", trunk_length=0.8, trunk_width=0.08, start=0.35,
                     counts=(8, 4, 3), angles=(40.0, 40.0, 40.0), ratios=(0.7, 0.5, 0.45),
                     tropism=0.25, split=0.25, excurrent=True, whorled=True, leaf="palmate", leaf_size=0.055,
                     leaf_density=1.8),
    "japanese_maple": replace(_BROAD, envelope="hemispherical", levels=3, trunk_length=0.5,
                              trunk_width=0.06, start=0.45, counts=(5, 4, 3), angles=(60.0, 45.0, 40.0),
                              ratios=(0.95, 0.35, 0.5), weeping=True, curve=25.0, tropism=0.0,
                              split=0.5, leaders=3, leaf="palmate", leaf_size=0.035, leaf_density=1.4,
                              gnarl=0.35),
    "ginkgo": replace(_BROAD, envelope="tend_flame", trunk_length=1.3, trunk_width=0.065, start=0.25,
                      counts=(9, 3, 0), levels=2, angles=(50.0, 40.0, 0.0), ratios=(0.45, 0.45, 0.0),
                      tropism=0.3, split=0.05, excurrent=True, leaf="fan", leaf_size=0.05,
                      leaf_levels=2, gnarl=0.25),
    "cherry_blossom": replace(_BROAD, envelope="hemispherical", trunk_length=0.5, trunk_width=0.08,
                              start=0.45, counts=(5, 4, 3), angles=(55.0, 45.0, 40.0),
                              ratios=(0.95, 0.55, 0.5), curve=-45.0, tropism=-0.1, split=0.45, leaders=3,
                              leaf="blossom", leaf_size=0.04, leaf_density=1.6, gnarl=0.35),
    "redwood": replace(_CONIFER, envelope="tend_flame", trunk_length=2.0, trunk_width=0.1, start=0.35,
                       counts=(20, 4, 0), angles=(80.0, 40.0, 0.0), ratios=(0.22, 0.4, 0.0),
                       tropism=-0.1, leaf="scale", leaf_size=0.03, leaf_density=2.4),
    "palm": replace(_PALM, counts=(16, 0, 0), ratios=(0.3, 0.0, 0.0), curve=0.0, tropism=0.0),
    "coconut_palm": replace(_PALM, trunk_length=1.55, trunk_width=0.045, curve=-60.0, tropism=-1.0,
                            counts=(13, 0, 0), fruit="coconut", gnarl=0.15),
    "birch": replace(_BROAD, envelope="flame", trunk_length=1.3, trunk_width=0.045, start=0.3,
                     counts=(10, 4, 3), angles=(40.0, 50.0, 50.0), ratios=(0.45, 0.5, 0.45),
                     tropism=-0.15, split=0.05, excurrent=True, leaf="ovate", leaf_size=0.03,
                     leaf_density=1.6, leaf_levels=2, gnarl=0.2),
    "willow": replace(_BROAD, envelope="hemispherical", trunk_length=0.8, trunk_width=0.1, start=0.5,
                      counts=(6, 7, 3), angles=(45.0, 60.0, 20.0), ratios=(0.75, 0.9, 0.5), curve=0.0,
                      tropism=0.2, split=0.35, leaders=3, leaf="lanceolate", leaf_size=0.045,
                      leaf_density=1.8, gnarl=0.2, weeping=True),
    "pine": replace(_CONIFER, envelope="tapered_cylindrical", trunk_length=1.5, trunk_width=0.07,
                    start=0.5, counts=(12, 5, 0), angles=(70.0, 40.0, 0.0), ratios=(0.38, 0.45, 0.0),
                    curve=15.0, tropism=0.15, whorled=False, leaf="needle", leaf_size=0.05,
                    leaf_density=2.0, leaf_levels=1, gnarl=0.35),
    "spruce": replace(_CONIFER, curve=-20.0, tropism=-0.4),
    "fir": replace(_CONIFER, envelope="conical", counts=(18, 7, 0), angles=(65.0, 55.0, 0.0),
                   ratios=(0.32, 0.3, 0.0), tropism=0.45, leaf="needle", leaf_size=0.035),
    "cypress": replace(_CONIFER, envelope="flame", trunk_length=1.7, trunk_width=0.05, start=0.06,
                       counts=(24, 4, 0), angles=(25.0, 30.0, 0.0), ratios=(0.2, 0.45, 0.0),
                       tropism=0.6, whorled=False, leaf="scale", leaf_size=0.04, leaf_density=3.0),
    "baobab": replace(_BROAD, envelope="inverse_conical", levels=2, trunk_length=0.75, trunk_width=0.3,
                      start=0.92, counts=(7, 4, 0), angles=(55.0, 45.0, 0.0), ratios=(0.45, 0.5, 0.0),
                      curve=15.0, tropism=0.3, split=0.2, excurrent=True, leaf="round",
                      leaf_size=0.035, leaf_density=0.7, gnarl=0.45),
    "acacia": replace(_BROAD, envelope="inverse_conical", trunk_length=0.55, trunk_width=0.06,
                      start=0.6, counts=(4, 4, 4), angles=(45.0, 50.0, 55.0), ratios=(1.1, 0.6, 0.5),
                      curve=-10.0, tropism=0.0, split=0.6, leaders=3, leaf="scale", leaf_size=0.03,
                      leaf_density=2.2, gnarl=0.35),
    "elm": replace(_BROAD, envelope="inverse_conical", trunk_length=0.7, trunk_width=0.08, start=0.5,
                   counts=(5, 5, 3), angles=(30.0, 35.0, 40.0), ratios=(1.0, 0.5, 0.45), curve=-15.0,
                   tropism=0.1, split=0.4, leaders=3, leaf="ovate", leaf_size=0.035),
    "poplar": replace(_BROAD, envelope="flame", trunk_length=1.6, trunk_width=0.055, start=0.3,
                      counts=(20, 3, 0), levels=2, angles=(20.0, 25.0, 0.0), ratios=(0.3, 0.5, 0.0),
                      tropism=0.6, split=0.0, excurrent=True, leaf="ovate", leaf_size=0.035,
                      leaf_density=1.3, leaf_levels=2),
    "beech": replace(_BROAD, envelope="spherical", trunk_length=0.85, trunk_width=0.085, start=0.3,
                     counts=(8, 4, 3), angles=(55.0, 40.0, 40.0), ratios=(0.6, 0.5, 0.45), tropism=-0.1,
                     split=0.2, excurrent=True, leaf="ellipse", leaf_size=0.045),
    "chestnut": replace(_BROAD, envelope="hemispherical", trunk_length=0.75, trunk_width=0.1, start=0.2,
                        counts=(7, 5, 3), angles=(105.0, 45.0, 40.0), ratios=(0.85, 0.5, 0.45),
                        tropism=0.3, split=0.3, leaders=3, leaf="lanceolate", leaf_size=0.075,
                        leaf_density=1.7),
    "apple": replace(_BROAD, envelope="spherical", trunk_length=0.45, trunk_width=0.07, start=0.5,
                     counts=(5, 4, 3), angles=(55.0, 45.0, 45.0), ratios=(0.9, 0.5, 0.45), curve=20.0,
                     tropism=0.0, split=0.4, leaders=3, leaf="round", leaf_size=0.035, gnarl=0.45),
    "olive": replace(_BROAD, envelope="hemispherical", trunk_length=0.35, trunk_width=0.11, start=0.65,
                     counts=(5, 5, 4), angles=(65.0, 45.0, 40.0), ratios=(1.0, 0.5, 0.45), curve=35.0,
                     tropism=0.0, split=0.5, leaders=4, leaf="lanceolate", leaf_size=0.03,
                     leaf_density=1.6, gnarl=0.6),
    "magnolia": replace(_BROAD, envelope="spherical", levels=2, trunk_length=0.75, trunk_width=0.07,
                        start=0.3, counts=(8, 4, 0), angles=(45.0, 40.0, 0.0), ratios=(0.6, 0.5, 0.0),
                        tropism=0.3, split=0.15, leaf="blossom", leaf_size=0.1, leaf_density=0.5),
    "eucalyptus": replace(_BROAD, envelope="tend_flame", trunk_length=1.4, trunk_width=0.06, start=0.45,
                          counts=(6, 4, 3), angles=(35.0, 45.0, 50.0), ratios=(0.55, 0.5, 0.45), curve=20.0,
                          tropism=-0.45, split=0.35, leaders=2, leaf="lanceolate", leaf_size=0.05,
                          leaf_density=0.8, gnarl=0.45),
    "banyan": replace(_BROAD, envelope="hemispherical", trunk_length=0.55, trunk_width=0.16, start=0.6,
                      counts=(6, 4, 3), angles=(70.0, 40.0, 40.0), ratios=(1.2, 0.5, 0.45), tropism=-0.05,
                      split=0.3, leaders=4, leaf="ovate", leaf_size=0.04, aerial_roots=True, gnarl=0.35),
    "dogwood": replace(_BROAD, envelope="cylindrical", levels=2, trunk_length=0.9, trunk_width=0.055,
                       start=0.3, counts=(8, 5, 0), angles=(84.0, 35.0, 0.0), ratios=(0.6, 0.45, 0.0),
                       tropism=0.0, split=0.0, excurrent=True, whorled=True, leaf="blossom",
                       leaf_size=0.035, leaf_density=1.2, gnarl=0.3),
    "juniper": replace(_CONIFER, envelope="tend_flame", trunk_length=0.8, trunk_width=0.07, start=0.1,
                       counts=(12, 5, 0), angles=(40.0, 45.0, 0.0), ratios=(0.5, 0.4, 0.0), tropism=0.3,
                       whorled=False, split=0.2, leaf="scale", leaf_size=0.035, leaf_density=2.4,
                       gnarl=0.55),
    "bonsai": replace(_BROAD, envelope="hemispherical", levels=2, trunk_length=0.55, trunk_width=0.11,
                      start=0.4, counts=(4, 5, 0), angles=(80.0, 50.0, 0.0), ratios=(0.8, 0.45, 0.0),
                      curve=-30.0, tropism=0.0, split=0.1, excurrent=True, leaf="scale", leaf_size=0.03,
                      leaf_density=3.0, gnarl=0.8),
    "young_tree": replace(_BROAD, envelope="tapered_cylindrical", levels=2, trunk_length=1.1,
                          trunk_width=0.035, start=0.45, counts=(7, 3, 0), angles=(40.0, 40.0, 0.0),
                          ratios=(0.35, 0.5, 0.0), tropism=0.4, split=0.0, excurrent=True,
                          leaf="ellipse", leaf_size=0.04, leaf_levels=2, gnarl=0.15),
    "bare_tree": replace(_BROAD, envelope="spherical", trunk_length=0.8, trunk_width=0.08, start=0.35,
                         counts=(6, 4, 2), angles=(45.0, 40.0, 40.0), ratios=(0.7, 0.55, 0.5),
                         tropism=0.15, split=0.25, leaders=3, leaf="none", gnarl=0.35),
    "dead_tree": replace(_BROAD, envelope="cylindrical", levels=2, trunk_length=1.0, trunk_width=0.09,
                         start=0.3, counts=(5, 3, 0), angles=(55.0, 50.0, 0.0), ratios=(0.45, 0.4, 0.0),
                         curve=-20.0, tropism=0.1, split=0.15, excurrent=True, leaf="none", gnarl=0.9),
    "bush": replace(_BROAD, envelope="spherical", levels=2, trunk_length=0.5, trunk_width=0.03,
                    start=0.3, counts=(5, 4, 0), angles=(35.0, 40.0, 0.0), ratios=(0.6, 0.5, 0.0),
                    tropism=0.2, split=0.3, excurrent=True, stems=6, leaf="ellipse", leaf_size=0.04,
                    leaf_density=1.4, leaf_levels=2),
    "topiary": replace(_BROAD, envelope="spherical", levels=2, trunk_length=0.9, trunk_width=0.04,
                       start=0.7, counts=(14, 5, 0), angles=(70.0, 60.0, 0.0), ratios=(0.2, 0.6, 0.0),
                       tropism=0.0, split=0.0, excurrent=True, leaf="round", leaf_size=0.06,
                       leaf_density=3.5, leaf_levels=3, gnarl=0.1),
    "bamboo": replace(_BROAD, envelope="cylindrical", levels=1, trunk_length=1.5, trunk_width=0.028,
                      start=0.45, counts=(9, 0, 0), angles=(35.0, 0.0, 0.0), ratios=(0.2, 0.0, 0.0),
                      curve=8.0, tropism=-0.3, split=0.0, excurrent=True, stems=5, leaf="lanceolate",
                      leaf_size=0.06, leaf_density=1.4, leaf_levels=1, gnarl=0.1),
}

FAMILY_NAMES: tuple[str, ...] = tuple(FAMILIES)
