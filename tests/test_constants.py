import pytest

from humanscene.constants import (
    CONTACT_SEGMENTS,
    INTERACTION_KINDS,
    INTERACTIONS,
    NODE_TYPES,
    OBJECT_CATEGORIES,
    SIZE_PRIORS,
    SIZE_SPREAD,
    interaction_kind,
)


@pytest.mark.parametrize(
    ("label", "kind"),
    [("sit_sofa", "sit"), ("walk", "stand"), ("lean_table", "touch"),
     ("lie_bed", "lie"), ("dance", "dance"), (None, "other")],
)  # fmt: skip
def test_interaction_kinds(label, kind):
    assert interaction_kind(label) == kind


def test_names_agree_with_each_other():
    assert set(INTERACTIONS.values()) == set(INTERACTION_KINDS)
    assert set(SIZE_PRIORS) == set(SIZE_SPREAD) == set(OBJECT_CATEGORIES)
    assert (*OBJECT_CATEGORIES, *CONTACT_SEGMENTS, "other") == NODE_TYPES
    assert all(min(size) > 0 for size in SIZE_PRIORS.values())
