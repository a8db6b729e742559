"""The detectors on pictures drawn with OpenCV at known places: ArUco markers (cv2.aruco.generateImageMarker
pasted on a textured background), colour discs, the face cascade; the KIND parser's refusals; the overlay."""
import cv2
import numpy as np
import pytest
from camera_scenes import draw_disc, drawn_face, paste_marker, textured

from pantilt.controller.camera.detect import Detection, make_detector, parse_kind
from pantilt.controller.camera.overlay import CENTRE_COLOUR, TARGET_COLOUR, draw_overlay, pixel_error
from pantilt.controller.errors import UsageError


@pytest.mark.parametrize("left_px, top_px, side_px", [(150, 90, 60), (21, 33, 48), (240, 160, 64)])
def test_an_aruco_marker_is_found_at_its_centre(left_px, top_px, side_px):
    image = textured(seed=left_px)
    true_u, true_v = paste_marker(image, 7, left_px, top_px, side_px)
    found = make_detector("aruco").detect(image)
    assert found is not None and found.label == "aruco 7"
    assert abs(found.u_px - true_u) < 1.0 and abs(found.v_px - true_v) < 1.0
    assert abs(found.size_px - side_px) < 2.0 and len(found.outline_px) == 4


def test_an_aruco_marker_is_found_wherever_it_is_pasted_on_the_texture():
    # (30, 66, 48), (30, 111, 48), (37, 30, 56): OpenCV's default minMarkerDistanceRate (0.125) loses these:
    # the outline of the marker's white margin is a candidate too close to the marker's own
    grid = [(left, top, 48 + 8 * (left % 3)) for left in range(30, 230, 23) for top in (30, 90, 150)]
    placements = [(30, 66, 48), (30, 111, 48), (37, 30, 56)] + grid
    errors_px = []
    for left_px, top_px, side_px in placements:
        image = textured(seed=left_px + top_px)
        true_u, true_v = paste_marker(image, 7, left_px, top_px, side_px)
        found = make_detector("aruco:7").detect(image)
        assert found is not None, (left_px, top_px, side_px)
        errors_px.append(max(abs(found.u_px - true_u), abs(found.v_px - true_v)))
    assert max(errors_px) < 1.0


def test_an_aruco_marker_at_a_fractional_place_is_found_to_a_fraction_of_a_pixel():
    # the picture shifted by a fraction of a pixel (bilinear, as a lens blurs an edge across two pixels)
    rng = np.random.default_rng(0)
    errors_px = []
    for seed in range(40):
        image = textured(seed=seed)
        left_px, top_px = (int(n) for n in rng.integers((30, 30), (200, 140)))
        true_u, true_v = paste_marker(image, 7, left_px, top_px, 56)
        du, dv = rng.random(2)
        shifted = cv2.warpAffine(image, np.float32([[1, 0, du], [0, 1, dv]]), (320, 240), flags=cv2.INTER_LINEAR)
        found = make_detector("aruco:7").detect(shifted)
        errors_px.append(np.hypot(found.u_px - true_u - du, found.v_px - true_v - dv))
    assert np.sqrt(np.mean(np.square(errors_px))) < 0.15 and max(errors_px) < 0.3   # 0.21 / 0.39 px unrefined


def test_aruco_with_an_id_takes_that_marker_and_no_other():
    image = textured()
    paste_marker(image, 3, 30, 40)
    true_u, true_v = paste_marker(image, 9, 200, 130)
    found = make_detector("aruco:9").detect(image)
    assert found is not None and found.label == "aruco 9"
    assert abs(found.u_px - true_u) < 1.0 and abs(found.v_px - true_v) < 1.0
    assert make_detector("aruco:11").detect(image) is None


def test_aruco_without_an_id_keeps_the_marker_nearest_the_previous_detection():
    detector = make_detector("aruco")
    first = textured()
    near = paste_marker(first, 4, 220, 140)
    assert detector.detect(first).label == "aruco 4"
    both = textured()
    paste_marker(both, 2, 30, 30, side_px=80)         # a second, larger marker in view, far from the first
    moved = paste_marker(both, 4, 214, 136)           # the followed one moved a little
    found = detector.detect(both)
    assert found.label == "aruco 4" and abs(found.u_px - moved[0]) < 1.0 and abs(found.v_px - moved[1]) < 1.0
    assert np.hypot(found.u_px - near[0], found.v_px - near[1]) < 10
    assert make_detector("aruco").detect(both).label == "aruco 2"     # a fresh detector takes the largest


def test_aruco_dictionary_is_configurable_and_an_unknown_one_is_one_line():
    image = textured()
    true_u, _ = paste_marker(image, 5, 100, 80, dictionary=cv2.aruco.DICT_5X5_100)
    assert make_detector("aruco").detect(image) is None               # not a DICT_4X4_50 marker
    found = make_detector("aruco", dictionary="DICT_5X5_100").detect(image)
    assert found is not None and abs(found.u_px - true_u) < 1.0
    with pytest.raises(UsageError, match=r"ArUco dictionary 'DICT_9X9' is unknown; allowed: .*DICT_4X4_50"):
        make_detector("aruco", dictionary="DICT_9X9")


def test_nothing_on_a_plain_texture():
    image = textured(seed=5)
    assert make_detector("aruco").detect(image) is None
    assert make_detector("color:100-140").detect(image) is None


@pytest.mark.parametrize("hue_deg, kind", [(120, "color:100-140"), (0, "color:340-20"), (350, "color:340-20"),
                                           (220, "color:200-250")])
def test_a_colour_disc_is_found_at_its_centre(hue_deg, kind):
    image = textured(seed=2)
    draw_disc(image, (97, 151), 20, hue_deg)
    found = make_detector(kind).detect(image)
    assert found is not None
    assert abs(found.u_px - 97) < 1.0 and abs(found.v_px - 151) < 1.0
    assert abs(found.size_px - 40) < 2.0 and found.confidence > 0.9


def test_colour_takes_the_largest_blob_and_ignores_other_hues_greys_and_specks():
    image = textured(seed=4)
    draw_disc(image, (60, 60), 10, 120)
    draw_disc(image, (250, 170), 25, 120)              # the largest green one
    draw_disc(image, (160, 60), 40, 30)                # orange: outside the range
    found = make_detector("color:100-140").detect(image)
    assert abs(found.u_px - 250) < 1.0 and abs(found.v_px - 170) < 1.0
    speck = textured(seed=4)
    draw_disc(speck, (100, 100), 2, 120)               # below the area floor
    cv2.circle(speck, (200, 100), 30, (128, 140, 128), -1)   # greenish grey: below the saturation floor
    assert make_detector("color:100-140").detect(speck) is None


def test_an_opencv_without_the_haar_cascades_refuses_face_in_one_line(monkeypatch):
    # OpenCV 5's opencv-python-headless has no CascadeClassifier (pyproject pins 4.x for it)
    monkeypatch.delattr(cv2, "CascadeClassifier")
    with pytest.raises(UsageError) as refused:
        make_detector("face")
    assert str(refused.value).startswith("--detect face: OpenCV ") and "\n" not in str(refused.value)
    assert "--detector CMD" in str(refused.value)


def test_face_finds_a_drawn_face_with_the_cascade_opencv_ships():
    detector = make_detector("face")                 # the pinned OpenCV 4 (no sample photo ships): a drawn face
    assert detector.detect(textured(seed=9)) is None
    for centre in ((160, 120), (100, 110), (220, 130)):
        found = detector.detect(drawn_face(centre, 130))
        assert found is not None and found.label == "face", centre
        assert abs(found.u_px - centre[0]) < 5 and abs(found.v_px - centre[1]) < 5 and 100 < found.size_px < 200


@pytest.mark.parametrize("kind, expected", [
    ("aruco", ("aruco", None, None)), ("aruco:7", ("aruco", 7, None)), ("ARUCO:12", ("aruco", 12, None)),
    ("color:100-140", ("color", None, (100.0, 140.0))), ("color:340-20", ("color", None, (340.0, 20.0))),
    ("face", ("face", None, None)),
])
def test_kinds_parse(kind, expected):
    spec = parse_kind(kind)
    assert (spec.kind, spec.marker_id, spec.hue_deg) == expected


@pytest.mark.parametrize("kind, says", [
    ("arucoo", "unknown detector"), ("aruco:x", "marker ID must be a whole number"), ("aruco:-1", "marker ID"),
    ("color", "hue range"), ("color:100", "hue range"), ("color:10-400", "hue range"), ("color:a-b", "hue range"),
    ("face:2", "unknown detector"), ("", "unknown detector"), ("yolo\x1b[2J", "unknown detector"),
])
def test_a_bad_kind_is_one_line_naming_it_and_what_is_allowed(kind, says):
    with pytest.raises(UsageError) as refused:
        make_detector(kind)
    message = str(refused.value)
    assert message.startswith(f"--detect {kind!r}".replace("\x1b", "\\x1b")) and says in message
    assert "aruco[:ID], color:H1-H2" in message and "\n" not in message and "\x1b" not in message


@pytest.mark.parametrize("dictionary, size", [("DICT_4X4_50", 50), ("DICT_5X5_100", 100), ("DICT_6X6_250", 250)])
def test_a_marker_id_beyond_its_dictionary_is_refused_and_its_last_id_is_found(dictionary, size):
    # the size is in the dictionary's name; such a marker does not exist, so it would never be found
    with pytest.raises(UsageError) as refused:
        make_detector(f"aruco:{size}", dictionary=dictionary)
    assert str(refused.value) == f"--detect 'aruco:{size}': {dictionary} has marker IDs 0..{size - 1} only"
    opencvs = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    last = cv2.aruco.generateImageMarker(opencvs, size - 1, 60)
    image = np.full((240, 320), 255, np.uint8)
    image[90:150, 130:190] = last
    found = make_detector(f"aruco:{size - 1}", dictionary=dictionary).detect(cv2.cvtColor(image, cv2.COLOR_GRAY2BGR))
    assert found is not None and abs(found.u_px - 159.5) < 0.5 and abs(found.v_px - 119.5) < 0.5


def test_the_overlay_draws_the_crosshair_the_target_and_the_pixel_error():
    image = np.zeros((240, 320, 3), np.uint8)
    found = Detection(250.0, 60.0, 30.0, 1.0, "aruco 7", ((235, 45), (265, 45), (265, 75), (235, 75)))
    drawn = draw_overlay(image, found)
    assert image.max() == 0                                          # the frame itself is left alone
    assert tuple(drawn[120, 160 + 5]) == CENTRE_COLOUR               # the crosshair at the image centre
    assert tuple(drawn[60, 250]) == TARGET_COLOUR                    # a cross on the target
    assert tuple(drawn[45, 250]) == TARGET_COLOUR                    # its outline
    assert pixel_error(found, (159.5, 119.5)) == (90.5, -59.5)
    assert drawn[220:240, 0:150].any()                               # the status line
    lost = draw_overlay(image, None, centre_px=(100.0, 100.0))
    assert tuple(lost[100, 100 + 5]) == CENTRE_COLOUR and not (lost == np.array(TARGET_COLOUR)).all(axis=2).any()
