import numpy as np

from humanscene.body.derive_segments import derive_anny_segments
from humanscene.constants import CONTACT_SEGMENTS


def test_shipped_segments_match_their_derivation(anny_body):
    derived = derive_anny_segments(anny_body.model)
    for name in CONTACT_SEGMENTS:
        assert np.array_equal(derived[name], anny_body.segments[name].numpy()), name
