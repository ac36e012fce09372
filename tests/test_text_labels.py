from intergen_phys.data.text_labels import swap_left_right_words


def test_word_swap_default_and_official():
    text = "Left hand turns counterclockwise; the right one is leftover clockwise"
    assert swap_left_right_words(text) == "Right hand turns clockwise; the left one is leftover counterclockwise"
    official = swap_left_right_words(text, official=True)
    assert "rightover" in official and "countercounterclockwise" in official
