"""The plain caption (the sentence a new user types) read from a clip's executed, measured segments."""
from kirin_core.data.captions import plain_caption


def test_a_straight_gallop_is_the_plain_sentence():
    segs = [{"name": "rotary_gallop", "kind": "gait", "path": "straight", "backward": False}]
    assert plain_caption(segs, "dog") == "A dog gallops forward."


def test_paths_backward_sequences_and_articles():
    segs = [{"name": "trot", "kind": "gait", "path": "left", "backward": False},
            {"name": "idle", "kind": "behaviour"},
            {"name": "walk", "kind": "gait", "path": "straight", "backward": True}]
    assert plain_caption(segs, "elephant") == "An elephant trots and turns left, then stands still, then walks backward."
    circle = [{"name": "canter", "kind": "gait", "path": "circle_right", "backward": False}]
    assert plain_caption(circle, "horse") == "A horse canters in a circle to the right."


def test_repeated_segments_are_said_once_and_empty_says_nothing():
    segs = [{"name": "trot", "kind": "gait", "path": "straight"}, {"name": "trot", "kind": "gait", "path": "straight"},
            {"name": "sit", "kind": "behaviour"}]
    assert plain_caption(segs, "wolf") == "A wolf trots forward, then sits down."
    assert plain_caption([], "wolf") == ""
