"""Which able-bodied reference the live plots show, and the short label that says so on each of them.

The loaded profile's choice when it has one (`Profile.reference`: the band of its data set nearest the patient's
dimensionless speed); else the virtual patient's speed band in the default data set; else slow walking, the band
nearest the paper's 0.8 m/s. Cheap (at most a check that a data set's file exists), so the refresh thread calls it every
frame.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..profiles import PatientReference, Profile
from ..reference import DEFAULT_DATASET, SPEED_BANDS, ReferenceChoice, available_datasets, choose_reference, dataset
from .style import MUTED, esc


@dataclass(frozen=True)
class ShownReference:
    choice: ReferenceChoice
    source: str
    """Where the choice comes from, in a few words ("from the profile, v* 0.27")."""
    from_profile: bool = False

    @property
    def name(self) -> str:
        """"Schwartz 2008 (children), Slow"."""
        return self.choice.name

    @property
    def label(self) -> str:
        """The line every plot shows: "reference: Schwartz 2008 (children), Slow (from the profile, v* 0.27)"."""
        return f"reference: {self.name} ({self.source})"

    @property
    def toe_off_pct(self) -> float:
        return dataset(self.choice.dataset).bands[self.choice.band].toe_off_pct


def profile_source(ref: PatientReference) -> str:
    return f"from the profile, v* {ref.dimensionless_speed:.2f}"


def shown_reference(profile: Profile | None, status: Mapping[str, Any] | None) -> ShownReference:
    """The reference of the loaded profile, else of the virtual patient's band, else slow walking."""
    if profile is not None and profile.reference is not None:
        ref = profile.reference
        if ref.dataset in available_datasets():
            return ShownReference(ref.choice, profile_source(ref), from_profile=True)
        # The profile names a data set this computer does not have: the shipped one at the same speed, said so.
        return ShownReference(choose_reference(ref.dimensionless_speed),
                              f"the profile's {ref.dataset} is not on this computer, v* {ref.dimensionless_speed:.2f}",
                              from_profile=True)
    speed = ((status or {}).get("sim") or {}).get("speed")
    if speed in SPEED_BANDS:
        return ShownReference(ReferenceChoice(DEFAULT_DATASET, speed), "the virtual patient's band")
    return ShownReference(ReferenceChoice(), "default: no walking speed in the profile")  # Slow: the paper's 0.8 m/s


def reference_label(shown: ShownReference, testid: str = "reference-label", short: bool = False) -> str:
    """The short visible line naming the reference a plot shows (the band's v* and the citation on hover);
    `short`: without where the choice comes from (then on hover too), where a line counts."""
    title = f"{shown.choice.label}, {shown.source}. {dataset(shown.choice.dataset).citation}"
    text = f"reference: {shown.name}" if short else shown.label
    return (f"<div data-testid='{testid}' style='padding:0 4px;color:{MUTED}' title='{esc(title)}'>"
            f"{esc(text)}</div>")
