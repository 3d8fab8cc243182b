import numpy as np
import pytest
from scipy import ndimage

from reebpose import studio
from reebpose.config import SilhouetteParams
from reebpose.errors import FormatError, InputError
from reebpose.silhouettes import clean_mask, frame_source, median_background, read_frames, subtract_background


def _iou(a, b) -> float:
    return float((a & b).sum() / (a | b).sum())


def _scene(seed: int = 0, width: int = 320, height: int = 240):
    """A textured wall, a shaded person in clothes of two colours, a soft shadow at the feet, sensor noise.

    Returns the clean plate, the frame, the true silhouette and the shadow's strength (H, W) in [0, 1].
    """
    rng = np.random.default_rng(seed)
    cam = studio.look_at("c", [2.6, 0.3, 1.1], [0.0, 0.0, 0.88], width, height, 250.0)
    person = studio.capsule_person(arm_raise=0.5, stride=0.2, turn=0.3)
    truth = studio.render_capsules(cam, person)
    texture = ndimage.gaussian_filter(rng.normal(0, 1, (height, width, 3)), (4, 4, 0))
    v = np.linspace(0, 1, height)[:, None, None]
    wall = np.clip(150 + 25 * v * [1.0, 0.8, 0.6] + 400 * texture, 0, 255)  # warm gradient, blotchy texture
    shadow = np.zeros((height, width))
    rows, cols = np.nonzero(truth)
    foot_row, mid_col = rows.max(), int(np.median(cols))
    shadow[max(0, foot_row - 12) : foot_row + 6, max(0, mid_col - 70) : mid_col + 40] = 1.0
    shadow = ndimage.gaussian_filter(shadow, 6)
    background = wall * (1 - 0.45 * shadow[..., None])  # soft, colourless shadow on the wall and floor
    shade = 0.55 + 0.45 * np.clip(ndimage.gaussian_filter(truth.astype(float), 5) * 1.6 - 0.3, 0, 1)
    clothes = np.where((np.arange(height) < foot_row - 0.45 * (foot_row - rows.min()))[:, None, None],
                       [60.0, 110.0, 190.0], [70.0, 60.0, 50.0])  # blue shirt, brown trousers
    frame = np.where(truth[..., None], clothes * shade[..., None], background)
    noisy = lambda a: np.clip(a + rng.normal(0, 6.0, a.shape), 0, 255).astype(np.uint8)  # noqa: E731
    return noisy(wall), noisy(frame), truth, shadow / shadow.max()


def test_person_is_separated_from_a_textured_background_and_its_shadow():
    for seed in (0, 1):
        plate, frame, truth, shadow = _scene(seed)
        mask = subtract_background(frame, plate)
        assert _iou(mask, truth) >= 0.97  # measured 0.989 and 0.995
        assert (mask & (shadow > 0.2) & ~truth).sum() < 0.02 * (shadow > 0.2).sum()


def test_without_shadow_suppression_the_shadow_joins_the_person():
    plate, frame, truth, _ = _scene(seed=1)
    strict = SilhouetteParams(shadow_low=0.95)
    assert (subtract_background(frame, plate, strict) & ~truth).sum() > 10 * (subtract_background(frame, plate) & ~truth).sum()


def test_clean_mask_drops_specks_and_keeps_limbs():
    mask = np.zeros((100, 100), bool)
    mask[20:80, 40:60] = True  # body
    mask[30:32, 60:90] = True  # a thin arm, 2 px wide
    mask[60:63, 70:80] = True  # a hand cut off by a crack (30 px: above 2% of the body)
    mask[5, 5] = mask[90, 10] = True  # noise
    mask[50, 50] = False  # a crack
    out = clean_mask(mask)
    assert not out[5, 5] and not out[90, 10] and out[50, 50]
    assert out[31, 85] and out[61, 75]


def test_median_background_removes_a_moving_person():
    plate, frame, truth, _ = _scene()
    frames = [np.roll(frame, 60 * i, axis=1) for i in range(5)]  # the person at five places
    frames = [np.where(np.roll(truth, 60 * i, axis=1)[..., None], f, plate) for i, f in enumerate(frames)]
    bg = median_background(frames)
    assert np.abs(bg - plate.astype(np.float32)).max() < 1.0


def test_image_folder_frames_in_name_order(tmp_path):
    from PIL import Image

    for i in (2, 0, 1):
        Image.fromarray(np.full((4, 6, 3), 10 * i, np.uint8)).save(tmp_path / f"{i:04d}.png")
    frames = list(read_frames(frame_source(tmp_path)))
    assert [int(f[0, 0, 0]) for f in frames] == [0, 10, 20]


def test_bad_inputs_say_what_is_wrong(tmp_path):
    with pytest.raises(InputError, match="image is 4x3 but its background is 5x3"):
        subtract_background(np.zeros((3, 4, 3), np.uint8), np.zeros((3, 5, 3), np.uint8))
    with pytest.raises(FormatError, match="no images"):
        frame_source(tmp_path)


def test_cli_writes_the_silhouettes_of_a_sequence(tmp_path):
    from PIL import Image

    from reebpose import cli
    from reebpose.core import Cameras
    from reebpose.io.cameras import write_cameras
    from reebpose.io.sequence import SequenceDir

    base = studio.look_at("x", [2.6, 0.3, 1.1], [0.0, 0.0, 0.88], 320, 240, 250.0)
    cams = Cameras(tuple(type(base)(name, 320, 240, base.K, base.R, base.t) for name in ("left", "right")))
    seq, raw, plates = tmp_path / "seq", tmp_path / "raw", tmp_path / "plates"
    write_cameras(cams, seq / "cameras.json")
    truths = {}
    for k, name in enumerate(cams.names):
        plate, frame, truths[name], _ = _scene(seed=k)
        (raw / name).mkdir(parents=True)
        plates.mkdir(exist_ok=True)
        Image.fromarray(plate).save(plates / f"{name}.png")
        for i in range(3):
            Image.fromarray(frame).save(raw / name / f"img_{i:03d}.png")
    args = ["silhouettes", str(seq), "--images", str(raw), "--backgrounds", str(plates)]
    assert cli.main(args) == 1  # no sequence.json yet and no --bounds
    assert cli.main(args + ["--bounds=-1,-1,0,1,1,2"]) == 0
    frames = SequenceDir(seq)
    assert len(frames) == 3 and frames.source == "silhouettes"
    for name, mask in zip(cams.names, frames.frame(2).silhouettes):
        assert _iou(mask, truths[name]) >= 0.97
    assert cli.main(["silhouettes", str(seq), "--images", str(raw), "--backgrounds", str(tmp_path)]) == 1


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # imageio tries its legacy plugins on the way
def test_a_video_without_a_decoder_says_how_to_get_one(tmp_path):
    from reebpose.errors import MissingDependencyError

    video = tmp_path / "cam0.mp4"
    video.write_bytes(b"not really a video")
    with pytest.raises((MissingDependencyError, FormatError), match="reebpose\\[video\\]|cannot decode"):
        list(read_frames(frame_source(video)))
