"""Frozen parameter dataclasses: the only home of defaults.

Each step takes its own params object; the CLI builds its flags from these
fields (``reebpose.commands.flags``), so a default lives here and nowhere else.
Every field says why it has its value.
"""

from __future__ import annotations

from dataclasses import dataclass


# --- hull -----------------------------------------------------------------
@dataclass(frozen=True)
class HullParams:
    min_cameras: int = 0  # a voxel is kept when seen inside by all cameras but this many (0 = strict visual hull)
    speck_area: int = 0  # pixels: silhouette specks and enclosed holes this small are removed / filled before carving (0 = off; a 5 px hole of `degrade --noise` is 21 px)
    close_radius: int = 1  # pixels: a noisy silhouette is closed with a disc this size before carving (0 = off); 3 bridges 5 px holes on the edge too but fills the body's own corners (neck, armpits): measured at 5% noise over 20 frames, MPJPE 35.0 / 42.0 mm at 3, 35.8 / 37.6 at 1 with hole_share (cmu_05_06 / cmu_55_01; clean 32.7 / 37.3); strict hull x2.3-8.9
    hole_share: float = 0.01  # a noisy silhouette's enclosed holes up to this share of its area are filled too (0 = off); 0.005 / 0.02 measured the same on the fit, but 0.005 misses a 5 px hole (21 px) in the demo's 4000 px silhouettes
    noise_evidence: int = 10  # a silhouette is noisy (repaired) with this many specks + small holes (repair.noise_evidence): clean renders <= 5, 0.1% noise ~10, 0.5% >= 44 (0 = repair every one)
    crop: bool = True  # return only the grid block around the hull (+1 empty voxel): same voxels, 20 MB less per 1 cm frame


#: the hull with no repair: every mask carved as it comes (`estimate --close-radius 0 --hole-share 0`)
STRICT_HULL = HullParams(close_radius=0, hole_share=0.0)

@dataclass(frozen=True)
class CalibCheckParams:
    voxel_size: float = 0.02  # metres; the check carves C + 1 hulls per frame, 2 cm keeps that about a second
    frames: int = 3  # frames checked, spread over the sequence (a pose can hide an error a movement shows)
    consistent_share: float = 0.97  # every silhouette explained at least this much = calibration agrees (measured 0.994 on a true rig)
    unexplained_ratio: float = 0.5  # without the suspect at most this share of the pixels left unexplained without any other camera (measured <= 0.4 at 2 deg)
    sight_line_deg: float = 15.0  # two cameras whose lines of sight through the capture volume's centre lie this close (from either side) see nearly the same or mirror-image silhouettes: one line (calibcheck.sight_lines)
    max_sight_gap_deg: float = 60.0  # a wider gap between neighbouring lines of sight round the up axis is warned of (calibcheck.widest_gap). Measured at 9e9fac1 (70 frames each of cmu_55_01 / cmu_131_03, 8-camera ring, 1 cm): all 8 cameras (4 lines) 32.1 / 34.9 mm; 5 cameras over half the ring (4 lines) 36.7 / 35.8; 4 adjacent (135 deg, 4 lines) 39.7 / 39.5; 4 spread round the ring (2 lines: opposite pairs, a 90 deg gap) 47.2 / 52.1; cam0, 1, 3, 5 (3 lines, a 90 deg gap) - / 53.0; every good layout's gap 45 deg


@dataclass(frozen=True)
class SilhouetteParams:
    chroma_threshold: float = 0.12  # colour change (relative to the background's brightness) that marks the person
    shadow_low: float = 0.45  # a pixel darkened to no less than this share of the background, same colour = shadow
    bright_high: float = 1.25  # brighter than this share of the background = person (a light shirt on a dark wall)
    dark_level: float = 12.0  # grey levels (0-255) below which colour is unreliable: the absolute difference decides
    dark_threshold: float = 30.0  # grey levels of absolute difference that mark the person where the background is dark
    open_radius: int = 0  # pixels; 0 = no opening: even 1 px erases forearms 2-3 px wide (the component filter drops specks)
    close_radius: int = 1  # pixels; closing fills cracks; 2+ px also fills the gaps between arm and body (measured IoU 0.99 / 0.98 / 0.96 at 1 / 2 / 3)
    min_component_share: float = 0.02  # components smaller than this share of the largest are dropped: specks go, a limb cut off by a crack stays
    fill_holes: bool = False  # False: gaps between arm and body are real holes of the silhouette



# --- health check and person selection (before the fit) --------------------
@dataclass(frozen=True)
class HealthParams:
    body_mass_index: float = 22.0  # kg/m^2: an average adult; expected volume = BMI x height^2 / density
    body_density: float = 1010.0  # kg/m^3 (a body is about as dense as water)
    min_volume: float = 0.015  # m^3: smaller parts are props or carving specks (a small adult's body is ~40 L)
    max_volume: float = 0.4  # m^3: larger parts are not one person (4 cameras' fat hull of a tall adult measured < 0.2)
    min_height: float = 0.6  # m: a crouching adult is about this tall; a 40 cm prop is not a person
    max_height: float = 2.6  # m: taller is not a person (raised arms of a 2 m adult ~2.5 m)
    units_factor: float = 10.0  # the largest part this many times taller than max_height (or shorter than min_height / this) is no person in metres: the frame fails, saying the input's units look wrong (a scan in millimetres: 1000x)
    min_part_share: float = 0.001  # parts below this share of all voxels are carving specks: counted, not listed
    attach_distance: float = 0.1  # m: an implausible part this close to the chosen person's box is kept with it (a hand cut off by a hole)
    volume_low: float = 0.7  # hull volume under this share of the expected body volume: warn (parts carved away)
    volume_high: float = 2.0  # over this share: warn (few cameras' phantom volume, or something else in the person)
    check_cameras: bool = True  # silhouette input: each camera's share of silhouette unexplained by the hull (1 coarse carve)
    camera_samples: int = 3  # reprojection sub-samples per coarse voxel side: 3 explains >= 0.976 of a true rig's silhouettes at a third of 5's cost
    suspect_above: float = 0.05  # some camera this much unexplained: run calibcheck's leave-one-out (C more carves) to name a suspect


# --- degradations (reebpose degrade) ------------------------------------------
@dataclass(frozen=True)
class DegradeParams:
    cameras: int = 0  # keep this many cameras spread round the ring (0 = all)
    noise: float = 0.0  # share of each silhouette's area punched out as holes, and the same area added as background speckle
    hole_radius: int = 2  # pixels: holes are discs this size (a 5 px hole is a cm-sized gap at 3 m)
    perturb_deg: float = 0.0  # rotate one camera's calibration by this angle about a random axis
    perturb_cm: float = 0.0  # and move its centre this far in a random direction
    perturb_camera: int = 0  # index of the camera whose calibration is perturbed (-1 = every camera, each its own way)
    clutter: bool = False  # add a 40 cm ball on the floor beside the person (a prop)
    clutter_radius: float = 0.2  # m
    second_person: bool = False  # add the same body, half a clip later, beside the person
    seed: int = 0  # random generator seed: the same degradation every run


# --- surface --------------------------------------------------------------
@dataclass(frozen=True)
class SurfaceParams:
    min_component_share: float = 0.0  # 0 = keep only the largest connected part (the person)
    fill_cavities: bool = True  # closed holes inside the body would add an inner surface with its own mu
    coarse_level: float = 0.25  # iso-level of the block-averaged occupancy: 0.5 erodes parts thinner than a block (a 1.5 cm hand vanished: its leaf sat 8 cm short); 0.25 keeps them, ~5 mm fatter
    mesh_spacing: float = 0.02  # metres per marching-cubes cell (finer voxels are block-averaged, then interpolated): mu is smooth; 0.025 makes mu + Reeb a third faster at 2 cm voxels but fattens and closes gaps (docs/measurements.md)


# --- geodesic -------------------------------------------------------------
@dataclass(frozen=True)
class GeodesicParams:
    base_points: int = 16  # measured (README): with clusters, mu's error vs exact is flat from 16 up (Hilaga et al. used 150); 0 = every vertex
    cluster_size: float = 0.035  # metres; Dijkstra on 3.5 cm vertex clusters: 3x faster than on a 2 cm mesh, max error of mu 0.042 instead of 0.022 (0 = on the mesh)
    graph: str = "diagonals"  # "edges" or "diagonals" (edges + quad diagonals): measured: max error of mu vs exact 0.022 instead of 0.065, for 2x the cost


# --- reeb -----------------------------------------------------------------
@dataclass(frozen=True)
class ReebParams:
    levels: int = 32  # mu ranges (aMRG-style; a power of 2 so L/2 is the parent resolution): ~3 cm bands along a limb
    root_range: float = 0.1  # the lowest range is [0, 0.1): mu is flat round the waist, so a thin first range would cut the trunk's band into front and back patches
    smooth_iterations: int = 3  # 1-ring averages of mu before cutting it into ranges: graph distances are jagged, and jagged mu cuts bands into specks
    min_region_area: float = 0.002  # m^2 (20 cm^2, ~6 vertices at 2 cm): smaller regions are specks of a band edge, absorbed by a neighbour
    prune_mu: float = 0.06  # a tip branch rising less than this in mu, or a loop spanning less, is noise (2 ranges); the head rises ~0.2, a hand-on-hip loop ~0.3


# --- fit ------------------------------------------------------------------
@dataclass(frozen=True)
class FitParams:
    method: str = "improved"  # "paper", "improved" or "baseline"
    search_half_angle_deg: float = 15.0  # paper eqs. 9-10: +-delta_eps around v_t
    search_step_deg: float = 3.0  # the paper's grid step: 11 x 11 directions within +-15 degrees
    cell: float = 0.02  # voxels pooled into 2 cm cells for scoring: 8x fewer points at 1 cm, same counts
    tip_match_distance: float = 0.15  # a fitted tip this close to a leaf node (m) counts as matched (paper 3.2)
    downstream_slack: float = 0.05  # m: a child's far node may lie this much closer to the root than its near node (graph noise)
    exclusive: bool = True  # improved: score only voxels no fitted part explains yet (parts stop sharing voxels)
    shell_weight: float = 0.5  # improved: minus this x voxels in the ring r..1.5r (an axis buried in the torso has a full ring)
    soft_edge: float = 1.0  # improved: every score's radius soft over this many scoring cells each way (search.Score.edge; 0 = each cell in or out by its centroid, eq. 2)
    first_step_deg: float = 20.0  # improved: the pattern search's first ring; wide, so a far-off v_t still converges
    last_step_deg: float = 1.5  # improved: stop when the ring is this small (1.5 deg x 0.45 m = 1 cm at the wrist)
    candidates: int = 3  # improved: sphere intersections kept per part, for backtracking (3 -> 4 with the two below, measured then: dev set 84 CMU frames 111.4 -> 103.6 mm, the sample routine 82.4 -> 62.8 mm; back to 3 with today's fit at 2bb3149, benches: the fit 38 -> 35 ms over 420 CMU frames, accuracy mixed: 42.8 -> 43.5 mm but PCK@100 96.6 -> 96.8 %, held-out bodies 53.5 -> 52.7, first frames 32.9 -> 32.4, the routine 42.2 -> 42.4; 2: 630 dev frames 46.4 -> 47.1)
    lower_candidates: int = 2  # improved: ... of them for a forearm or a shank (a lower part's options are sought once per upper alternative, so each kept intersection costs up to `candidates` searches). Dev copies at 63a9174, 3 -> 2: 420 CMU frames 43.20 -> 43.20 mm (3 frames moved by over 0.5 mm), held-out bodies 51.79 -> 51.80, the routine 42.27 -> 42.28, the first frames 32.69 -> 32.69; pattern searches per frame 72.7 -> 68.7, the fit 0.98x on the 420 frames' median and 0.97x on the first frames' (interleaved runs). 1: 42.38 (one cartwheel frame 699 -> 323 mm, the typical frames a little worse) / 52.51 mm, 3 frames swapped on the held-out bodies; 2 for the upper parts too: 43.29 / 51.62, 2 for the torso: 43.48 / 50.15 (cartwheel frames moving both ways)
    min_fill: float = 0.35  # improved: a child filled less than this share of its cylinder counts as failed
    facing: str = "torso"  # improved: the torso's lateral axis from "torso" (the widest direction of its cross-section: median 9 deg from the true hip line where "limbs" was 30, over 160 CMU + routine frames; dev set 84 CMU frames 80.5 -> 67.7 mm, routine 21 frames 78.4 -> 71.5, 420 CMU frames 75.1 -> 74.6, fit 44 -> 31 ms with the refit below at 60 deg), "limbs" (the turn from which shoulders and hips grow the best limbs) or "girdles"
    pelvis_cone_deg: float = 35.0  # improved: the pelvis's axis within this angle of the chest's, pointing down (no graph intersection within it: straight down the chest's). A spine bends sideways ~30 deg, and at 60 (the old fixed cone) the short, fat pelvis cylinder falls into a spread thigh in the cartwheel (49-59 deg off the chest), tilting the root's frame and the facing with it; measured at 657de77, 420 CMU frames / 84 dev (dev copies, bodies estimated at 60): 60: 53.8 / 59.2 mm; 40: 51.9 / 57.2; 35: 50.5 / 54.7; 30: 51.2 / 56.2; 25: 51.4 / 57.2. 35 waited (bb2b5dd) until the facing on the routine's turn held with the demo's body (57.5 -> 74.8 mm, frames 71-79 turned round): knee_cue_least below
    head_cone_deg: float = 40.0  # improved: the head's axis within this angle of the chest's (a neck bends, it does not fold; 60 -> 40 alone: the sample 82.4 -> 70.1 mm, CMU dev 111.4 -> 112.4)
    limb_prior: bool = True  # improved: also try each limb hanging down (the new Reeb graphs prune arm branches lying on the body)
    forearm_folded: bool = True  # improved: with limb_prior, also try each forearm folded back along its upper arm (a hand at the face or shoulder: its loop leaves no branch, and no other start points up). Dev copies, bodies re-estimated: 420 CMU frames 47.3 -> 47.1 mm (the hands-on-hips kind 47.5 -> 46.7, its right wrists 82 -> 65), held-out bodies 59.1 -> 58.5, fit 28 -> 29 ms
    forearm_rescue: bool = True  # improved: after the hypotheses, a kept fit's forearm that fills less than min_fill of its cylinder (every other part's voxels explained) is searched again from the body frame's six axes, kept when the whole fit's overlap rises (a hand held before the belly lies 60-80 deg from every start the fit had). Done after the hypotheses so no gate sees it (the same search inside the fit sent a cartwheel frame past upside_down_below, 225 -> 728 mm). Dev copies, 630 CMU frames: 420 frames 43.41 -> 43.20 mm, PCK@100 96.81 -> 96.90 % (cmu_131_03 tall body's right wrist 58 -> 39 mm), held-out bodies 52.07 -> 51.79, 95.0 -> 95.1 %; 206 forearms tried; the shanks too: no gain; gate 0.5: 3x the tries, 43.17 / 51.77
    up_prior: float = 0.0  # improved, with `up`: chest candidates x (1 + this x cos(angle to up)) + an up candidate; 0.15 measured worse on clean data (MPJPE 98.0 -> 100.9 mm, 6 CMU seqs, fit branch), so off
    chest_max_tilt_deg: float = 90.0  # improved, up known: chest candidates further than this from up are dropped (4 cameras: 417 -> 74 mm on 5 CMU frames, clean unchanged)
    upside_down: bool = True  # improved, with `up`: also fit with the chest pointing down, keep the better overlap (cartwheels, handstands)
    flip_margin: float = 0.05  # improved: the upside-down fit may overlap this much less and still win when a leaf below the waist looks like a head with the growth range widened to flip_growth_max (a cartwheel's head between the arms: growth 4.8-5.1); 0 = off. 420 CMU frames 74.0 -> 71.7 mm (dev copy), the 84 dev and 21 routine frames unchanged; 0.1: the same
    flip_growth_max: float = 5.5  # ... (a hand on the body: 4.7-5.3, but it also has to be the thickest tip by 1.3x and lie below the waist, and the flip is only tried when the upright fit overlaps poorly)
    upside_down_below: float = 0.52  # ... tried only when the upright fit's IoU with the voxels is below this (measured at 1 cm, 8 cameras: right fits 0.45-0.65, upside-down frames fitted upright 0.35-0.40; 1 = always). 0.45 -> 0.52, with the flip also tried when the head leaf lies above the waist (a handstand's legs held together make the thickest tip: cmu_05_06's cartwheel frames fitted upright at IoU 0.46-0.51, never flipped): dev copies at 3b0378b, each frame's own fit (no refits from the neighbours, no renaming, no filter): the cartwheel at 30 fps 235.5 -> 215.9 mm, the held-out bodies' upside-down frames 246.6 -> 243.1, the five more bodies' 201.2 -> 189.3, upright frames unchanged (36.97 / 41.67 -> 41.57 / 39.39 -> 39.40), 1-2 % more whole fits; through the sequence's steps 39.71 / 42.61 -> 42.52 / 40.98 -> 40.96 mm, the cartwheel 92.00 -> 93.00. Each alone, the cartwheel's own fits: 228.5 (the flip with a head leaf above) / 222.6 (0.52). 4 cameras (reebpose degrade --cameras 4, estimate): cmu_55_01 47.2 -> 47.2 mm, cmu_05_06 60.6 -> 61.3
    head_cue: str = "inverted"  # improved, with `up`: the head leaf (the thickest tip) orients the torso: "off", "inverted" (only when it lies below the waist; found above it, no upside-down hypothesis was tried before 29a0c86, see upside_down_below: then cmu_55_01 4 cameras 146 -> 85 mm on 10 frames, 420 CMU frames 74.6 -> 73.7) or "always"
    head_cue_ratio: float = 1.3  # ... the head leaf must hold this many times the voxels of any other tip (within head_cue_reach) to be trusted
    head_cue_reach: float = 0.10  # m for a 1.75 m body (scaled with the height): the sphere around each leaf whose voxels are counted
    head_cue_merge: float = 0.45  # m for a 1.75 m body: of two leaves this near along the graph only the outer one is a tip for the head test (headleaf.outer_leaves: an exact body's face leaf; 0 = off)
    head_cue_growth: tuple[float, float] = (2.6, 4.7)  # ... and a sphere twice as wide around it this many times as many (a head on a neck: 2.9-5.1 over 548 CMU and routine frames, 2.6-3.0 on colour-extracted masks, whose shadowed neck is carved thinner; the thickest tip when it is not the head: 4.5-6.0 (a hand on the body); two feet together ~2.3). 2.6 instead of 3.0: the extracted cmu_55_01 frames' body 1.71 -> 1.61 m (truth 1.63) and 72.7 -> 58.9 mm; 420 + 84 + 21 + 20 other dev frames unchanged
    facing_refit_deg: float = 60.0  # improved: the feet's facing this far from the fitted torso's: fit again turned to the feet's (with "limbs" facing 30 deg was best, 45 -> 30: CMU dev 111.4 -> 109.1 mm; with "torso" facing the refit hardly matters: 20, 30, 45, 60, never: 420 CMU frames 74.7, 74.6, 74.8, 74.6, 73.8 mm; 60 keeps it for the turns the torso gets wrong; 180 = never)
    inverted_knees: float = 0.0  # improved: with the chest pointing down, the knees' weight in the facing's sign (the feet's is 1): upside down the legs hang straight and the knees say little (with the fitted legs right, the feet alone gave the sign right on 19 of 20 cartwheel frames, the feet and knees on 14). 420 CMU frames 53.7 -> 52.8 mm, swapped frames 11 -> 10; upright frames unchanged (the knees kept there: feet alone 58.5 -> 59.0 mm). Not kept (at 6f8abe7): each knee's offset capped at 4 / 8 / 12 cm on every frame: 58.2 / 57.8 / 57.9 mm over the 420 (58.5), 84 dev 59.7 (59.6)
    knee_cue_least: float = 0.045  # improved: a knee counts in the facing's sign only by how much its bend (the fitted knee's offset off the hip-ankle line) exceeds this share of the height. On straight legs the fitted knee's offset is the fit's scatter (the routine's 94 straight legs: 0.035 of the height median, p90 0.046, 26 mm behind the line on the turn, 30-60 mm ahead before it), and on the routine's turn it outweighed the feet (frames 71-79 turned round with the demo's body); true bends on the CMU clips: 0.074 median. Dev copies (demo body on the 121 routine frames / 420 CMU / 84 dev / 4 + 8 cameras / colour + clean), with pelvis_cone_deg 35: 0: 51.1 / 50.5 / 54.7 / 48.6 / 40.5 mm; 0.03: 51.1 / 50.5; 0.04 and 0.05: 47.0 / 50.5 / 54.7 / 48.6 / 40.5; 0.07: 47.0 / 52.1; the knees off (feet only): 47.0 / 54.5. With the cone at 60: 0: 63.5 / 53.8 / 59.2; 0.04: 47.9 / 53.9 / 59.4
    facing_refit: str = "better"  # improved: keep that refit "always" or when its overlap is "better"
    root_centring: int = 10  # improved: mean-shift steps that move the graph's root across the torso to the middle of the voxels around it before the torso is fitted (the root band takes in an arm touching the flank; 0 = off). Measured with the two below: dev set 84 CMU frames 87.5 -> 68.9 mm, the 21-frame routine 86.8 -> 71.3, 420 CMU frames 91.3 -> 81.1
    root_centring_reach: float = 1.0  # ... the sphere's radius over the chest cylinder's (the three sets above: 1.0: 68.9 / 71.3 / 81.1 mm; 1.2: 78.5 / 71.8 / 78.3; 1.4: 78.4 / 75.7 / 79.3; 1.8: 82.5 / 74.5 / 76.5: the smallest, which thighs bent up to the waist pull least)
    root_centring_least: float = 0.03  # m for a 1.75 m body: a root whose first step would move it less than this stays where the graph put it
    root_centring_across: bool = True  # ... only across the torso's long axis: moving freely the root drifts along the spine, down to the hips in some frames, up to the chest in others (20 free steps: median frame 48 mm but 420 CMU frames 116 mm)
    waist_from_head: bool = True  # improved: when the head leaf is known, the whole fit is also done with the waist started the head and chest's length from it, toward the graph's root, and the fit overlapping the voxels more is kept (the lowest-mu band climbs to the chest when the arms spread or a leg rises: 40 cm above the hips on a CMU frame standing on one leg, arms out). With the three below, dev copies (bodies re-estimated), against 285a15c: 420 CMU frames 64.9 -> 61.4 mm (median frame 46.5 -> 44.7), the routine's 21 56.2 -> 49.2, cmu_55_01 4 + 8 cameras 57.1 -> 52.4, colour-extracted + clean 56.2 -> 46.7, 84 dev frames 58.8 -> 61.8 (cartwheel frames lost; median frame 47.2 -> 43.1); pattern searches per frame 102 -> 81 (with 0.58 below; 0.6: 59.9 / 48.1 / 52.2 / 44.1 / 61.1 mm, 92 searches)
    waist_from_head_skip: float = 0.03  # m: ... not tried when that start lies this near the first fit's waist (it mostly ends there too). At 6f8abe7, dev copies, 420 / 84 dev / routine 21 / 4 + 8 cameras: 0.03: 58.5 / 59.6 / 46.2 / 50.3 mm, 92 pattern searches per frame; 0: 57.7 / 57.9 / 43.9 / 50.0 but 107 searches (the fit over the 30 ms target); 0.05: 61.4 / 61.7 / 47.8 / 56.1, 75 searches
    waist_from_head_below: float = 0.6  # ... and only when the first fit's overlap (IoU) is below this: on the 420 frames it is then tried on 159 frames instead of 226 and keeps 5.7 of the 5.9 mm it gains when always tried (0.55: 28 frames, 4.0 mm; 0.58: 85, 5.1); tried always the fit takes 1.25x as long. With the dev copies' bodies re-estimated, 0.58 -> 0.6: 420 frames 61.4 -> 59.9 mm, 84 dev 61.8 -> 61.1, routine 21 49.2 -> 48.1, 4 + 8 cameras 52.4 -> 52.2, colour + clean 46.7 -> 44.1; 81 -> 92 pattern searches per frame (0.62: the same millimetres, 97 searches)
    torso_core: bool = True  # improved: the whole fit also done from the torso's core (torsocore: the voxels deeper than torso_core_depth x the chest's radius; its long axis is the spine), the best overlap kept: first the way along the axis the fit's spine points, then, when the fit overlaps the voxels less than upside_down_below, the other way (the graph's root sits 21-46 cm from the pelvis in a cartwheel, 6-20 cm on 28 of 504 CMU frames)
    torso_core_depth: float = 0.7  # ... the core: deeper inside the shape than this share of the chest's radius (exact distances on 4 cm cells; 420 CMU frames: 0.5-0.7 find a core on every frame, its axis 5.5 / 4.0 / 3.2 deg from the true spine, median; 0.7: at most 14 on the upside-down frames)
    torso_core_waist: float = 0.118  # ... the waist this share of the height below the core's centroid along its axis (the true pelvis: median 0.118 over 420 CMU frames, MAD 0.013; 0.101-0.126 on 149 other dev frames: other CMU frames, the routine, 4 cameras, colour-extracted masks)
    torso_core_skip: float = 0.08  # m: ... the way the fit points is not tried when its start lies this near the fit's waist. Dev copies, bodies re-estimated, 420 CMU frames: 0.08: 54.0 mm, fit 31 ms (the dev runner's median); 0.05: 52.9 mm, 41 ms; with waist_from_head off instead: 0.05: 54.3 mm, 31 ms; 0.03: 53.0, 44 ms (nearer starts win a millimetre by trying more fits, each costs a whole fit). Not skipped when the fit left a part without a sub-skeleton (its waist says little): dev copies at 01da954, 420 CMU frames 39.71 mm either way, held-out bodies 42.52 -> 42.43, five more 40.96 -> 40.95, the cartwheel at 30 fps 93.00 -> 91.86, the routine 37.72 -> 37.70; cmu_131_03's frames 150-270 on the heavy body (a motion no setting saw) 52.1 -> 50.6 through `reebpose estimate`; whole fits per frame 1.567 -> 1.598 on the held-out bodies, 1.469 -> 1.481 on the 420
    torso_core_below: float = 0.6  # ... and only when the fit overlaps the voxels (IoU) less than this (without it the first-frames bench's fit took 34 ms where it takes 29). Not kept: a body started there held within 8 cm along the spine (the head anchor dragged a cartwheel's body 20 cm on a head cylinder gone astray): 420 frames 53.8 -> 55.7 mm, 84 dev 59.2 -> 55.8 (the torso better, the limbs worse: pooled 54.7 -> 55.7)
    head_anchor_first: bool = True  # improved: the head fitted right after the torso and the body moved along the spine to put the crown on the head leaf before the limbs are fitted (a move over second_pass_move starts the limbs on a fresh graph), instead of fitting the limbs, moving, and fitting them again: 30 % fewer pattern searches; alone it loses the frames the first limbs' fit had saved (420 CMU frames 64.9 -> 69.5 mm, median frame 46.4), so it goes with waist_from_head
    refine_root: bool = True  # improved: move the fitted body to its best place (the Reeb root sits above the hips)
    root_search_down: float = 0.25  # m searched down the spine (measured: the root 8-21 cm above the hips on figures, 14 cm on CMU arms-up frames)
    inverted_anchor_down: float = 0.4  # m: with the chest pointing down, how far down the spine the body may move to put the crown on the head's leaf (in cartwheels the root band sits up to ~35 cm from the hips, toward the head: 0.25 -> 0.4 took 420 CMU frames 76.5 -> 74.0 mm, the 84 dev frames 78.6 -> 79.3 (their 4 cartwheel frames), upright frames unchanged; 0.5: 74.2)
    root_search_up: float = 0.08  # m searched up the spine
    root_search_step: float = 0.02  # m: a 2 cm grid (the cells' size)
    uncross_legs: bool = True  # improved: a fit whose knees lie the other way round along the lateral axis than its hips is also refitted with each thigh toward the other's knee (fit_improved.uncross_legs), kept when it overlaps the voxels more. In the cartwheel the first thigh took the other leg, raised past the horizontal. Dev copies (bodies re-estimated), at 104704c: 420 CMU frames 51.5 -> 49.0 mm (upside-down frames 230 -> 181: cmu_05_06's frames 11 and 17 on both bodies 274-341 -> 59-129 mm; one frame with the facing's sign wrong went 269 -> 539, its legs now as wrong as the sign), the demo's routine 121, the 84 dev, 4 + 8 cameras, colour + clean: unchanged. Not kept: a cone keeping each thigh within 90 deg + 30 / 45 / 60 of its side's outward axis (420 frames 52.3 / 52.8 / 53.0 mm: a thigh raised past the horizontal crosses less than 45 deg, and with the facing's sign wrong the cone forced both legs wrong)
    second_pass: bool = True  # improved: after a big root move, fit the limbs again from the graph (not only locally)
    refit_least_move: float = 0.015  # m: a smaller move of the fitted body is not followed by the local refit of every part (with the head anchored first the move is mostly the across-spine search's 0 or 3 cm): with the waist-from-the-head hypothesis tried on every frame, 106 -> 99 pattern searches per frame and 420 CMU frames 61.5 -> 60.9 mm
    second_pass_move: float = 0.04  # m: a smaller move only needs the local refit. Dev copies at 18d36de, 0.06 -> 0.04: 420 CMU frames 43.20 -> 42.73 mm, PCK@100 96.89 -> 97.02 % (cmu_131_03's hands on hips: 39.4 -> 38.2 and 41.5 -> 40.9), held-out bodies 51.80 -> 51.55, the routine 42.28 -> 41.18, the first frames 32.69 -> 32.66; the same pattern searches (68.7 a frame) and fit time (1.007x median, 0.996x mean, interleaved): a second pass from the graph replaces a local refit. 0.05: 43.00 / 51.72; 0.03: 42.79 / 52.00 (3 frames swapped); 0.02: 42.61 / 51.44, 8 % more searches; 0: 42.46 / 50.95, 1.66x the searches
    root_pass_candidates: int = 0  # improved, with second_pass and refine_root: > 0, the first limbs' fit keeps this many sphere intersections per upper part (root_pass_lower_candidates per lower part) and only places the body (refine_root); the limbs are then always fitted again from the graph with candidates / lower_candidates; 0 = the first fit kept unless the body moves over second_pass_move. Dev copies at ea14494, 2 (and 1): 420 CMU frames 42.73 -> 41.70 mm, PCK@100 97.02 -> 97.14 %, frames not upside down 37.55 -> 36.83; held-out bodies 51.55 -> 50.43 (upright 41.48 -> 40.09); the routine 41.18 -> 40.33; the first frames 32.66 -> 32.37; but the fit 1.32x slower (interleaved runs, 98 pattern searches a frame instead of 69): off, for the 30 ms target. 3 and 2 with the arms left out of the first fit: 41.52 / 54.19 mm (the cartwheel worse); without the hanging and folded starts in the first fit: 41.62 / 50.51 mm, 1.26x; instead a second pass whenever the first fit overlaps the voxels less than 0.6 (where the root pass gains: -1.9 mm on 161 frames at 0.55-0.6, -6.5 on 15 below, -0.15 above): 42.93 / 51.52 mm; 1 and 1: 43.10 / 50.82; the first fit's last ring 5 deg: 41.53 / 54.22
    root_pass_lower_candidates: int = 1  # ... and per lower part (forearm, shank)
    baseline_half_angle_deg: float = 30.0  # baseline: each part searched within this cone of its previous direction


# --- body size (estimated per person when no --body file is given) ----------
@dataclass(frozen=True)
class BodyParams:
    sample_frames: int = 9  # frames spread over the sequence whose voxels and Reeb graphs measure the person
    fit_frames: int = 6  # of those, frames fitted at each length scale (the scale search costs ~5 x this many fits)
    height_from: str = "head_foot"  # the height estimate: "head_foot" (the graph path from the head leaf to a foot: within -1.4..+1.7 % on 6 CMU clips x bodies, 70 frames each, where "graph" was -9..+5 %), or "graph" (the leaf-to-leaf median; then the voxels' extent)
    head_foot_smoothing: float = 0.075  # the head-to-foot path smoothed by a moving average this share of its length wide (each side, ~15 cm) before it is measured, so the graph's zig-zags and the foot's turn stop counting: its lower quartile over the height varies 1.04-1.07 (std 1.1 %) over 15 CMU and routine sequences where the raw path's (0 = raw, over body.HEAD_FOOT_RATIO) varied 1.12-1.23 (std 2.6 %). With the ratio below: 84 dev frames 72.8 -> 60.3 mm, the routine's 21 91.2 -> 56.8, cmu_55_01 on 4 + 8 cameras 98.9 -> 68.6 (its estimated height 1.69-1.73 m, truth 1.63), the 420-frame suite 66.5 -> 66.6
    head_foot_ratio: float = 1.06  # the smoothed path's lower quartile over frames / standing height (1.059: the mean over those 15 sequences; 1.05: 420 frames 67.5 mm, 84 dev 64.6, routine 52.7, 4 + 8 cameras 77.9: within the fit's noise)
    scales: str = "1.0"  # length scales tried on the height estimate, comma-separated; with several, the one whose cylinders best overlap the voxels (median IoU) wins. With the head-foot height the search only adds noise (the IoU is flat over +-6 %): 420 CMU frames 105.4 mm with "0.94,0.97,1.0,1.03,1.06" and the bias below, 91.3 mm without (the 21-frame routine 69.7 -> 86.8 mm: it is best at +4.5 %, CMU at 0 %: 97.3 mm at +2 %)
    scale_margin: float = 0.01  # another scale replaces the height's own (1.0) only when its median IoU is higher by this much: over +-6 % the IoU is flat within ~0.01 on carved hulls (the sample: 0.594-0.609) while the error swings 72-159 mm, so smaller differences are noise
    length_bias: float = 1.03  # with several scales: the chosen scale's lengths made this much longer (measured against 1.0 with the margin above: 1.0 took the bundled routine 108.9 -> 80.0 mm, left 420 CMU frames at 112.7 mm, but made cmu_55_01's 4-camera run 1.52x -> 2.87x and its colour run 0.81x -> 1.91x the clean MPJPE: not better everywhere, so 1.03 stays)
    up_votes: int = 3  # with no "up" in sequence.json, the world's up is the mean direction from the graph's root to the head leaf over the body's sample frames (headleaf.up_from_head_leaves), when the head test finds it on at least this many; without: the fit runs with no up. Measured on the 420 CMU frames: no up 41.83 mm, this 39.78, the true up 39.78 (the cartwheel clip's up came out 7-10 deg off)
    up_agreement: float = 0.7  # ... and when their mean is at least this long (unit votes: they agree within ~45 deg)
    up_snap_deg: float = 20.0  # ... and poses.bvh is written with the world axis within this of it as up (else as if z were)
    radius_quantile: float = 0.9  # each part's radius holds this share of the voxels nearest its axis (0.95: coverage 0.79 -> 0.83 but MPJPE 100.5 -> 117.6 on the sample)


# --- export (poses.bvh) ------------------------------------------------------
@dataclass(frozen=True)
class BvhParams:
    up: str = "y"  # the file's up axis: Blender's BVH importer expects Y up by default
    units: str = "m"  # m, cm, mm or in; Blender's importer (scale 1.0) reads metres


# --- sequence -------------------------------------------------------------
@dataclass(frozen=True)
class SequenceParams:
    workers: int = 0  # 0 = all cores
    retries: int = 1  # a frame whose worker died is retried this many times
    start_method: str = "forkserver"  # local workers start from a clean server process: safe when the parent has threads, unlike fork
    assemble_every: float = 30.0  # seconds between rewrites of poses.json/csv/bvh during a run, so they can be read mid-run (0 = at the end only)
    skip_missing: bool = False  # frame files missing (a dropped frame): estimate the others, each missing frame failed with its file named, a frame some cameras' silhouettes are missing from carved from the others (at least 3, over half: io.sequence.MIN_VIEWS; its health says so) (else the run stops before it starts, saying which)
    suspect_drop: float = 0.05  # a frame whose fit overlaps the voxels (IoU) this much less than the sequence's median is marked "suspect" in poses.json (quality.mark_suspect: 0.05 marked 20 of 630 CMU frames, 15 of them fitted over 100 mm off; 0 = none)
    reseed_suspects: bool = True  # improved fit: each suspect frame fitted again with the fits of the frames just before and after as extra starts, the new fit kept when it overlaps the voxels more (reseed.reseed_targets). Dev copies at 96c348d: 420 CMU frames 42.73 -> 41.06 mm, PCK@100 97.02 -> 97.10 % (19 frames fitted again, ~4 % more fit time); held-out bodies 51.55 -> 48.52 mm, 95.02 -> 95.21 % (3 frames swapped, 2 before); the routine (41.18) and the first frames (32.66) unchanged. The neighbour's facing searched again instead of kept: 44.08 / 49.05; every frame fitted again from its neighbours: 40.66 / 48.88 for 3x the fit time; gated by the overlap below a neighbour's instead: no better (41.1-41.7 / 48.5-49.2); the neighbour's limb axes as extra starts too: 41.17 / 49.69; a second round from the first round's fits: 43.81 / 48.43; the suspects' refit more thorough (root pass, 4 candidates, every hypothesis): 41.05-41.35 / 47.50-48.75 (the held-out bodies not used to choose)
    relabel_sides: bool = True  # the suspect frames' left/right names made to agree with the frames around them in poses.json/csv/bvh (relabel.relabel_sides; the frame files keep the fit's)
    relabel_margin: float = 0.02  # m: what renaming a suspect frame costs against how far its side joints move from the frames around it (relabel.side_namings; 630 CMU frames: 0.02 renamed 9, none worse; 0: 11, 2 worse)
    relabel_others: float = 0.1  # m: ... and renaming any other frame (inf: only suspect frames are renamed). A split cartwheel fitted confidently with its legs' names exchanged is no suspect: cmu_05_06's cartwheel at 30 fps (72 frames, two bodies) 187.2 -> 117.1 mm, swapped frames 20 -> 3 (0.05 and 0.08 the same; 0.15: 122.5, 7; 0.2: 124.5, 10); the 420 frames, the routine and the first frames unchanged; held out, the other two bodies 48.52 -> 44.87 mm, swapped 3 -> 0 (0.05: 48.71, 6)
    relabel_max_gap: float = 0.25  # s: frames further apart than this are not compared (relabel.linked_step: each keeps its names, as after a failed frame). The premise, that the side joints move less from one frame to the next than a left joint lies from its right one, fails when the frames are far apart: dev copies, the 1890 frames of 27 sequences (9 bodies x 3 clips) taken every 1st / 2nd / 3rd / 4th / 5th / 10th frame (10 / 5 / 3.3 / 2.5 / 2 / 1 fps), raw joints, without the relabelling against with it: 46.95 -> 43.66, 47.34 -> 43.92 mm, then 46.26 -> 58.24, 48.92 -> 70.94, 44.01 -> 62.48, 41.37 -> 113.91 (suspect frames alone renamed: 45.85, 46.56, 44.93, 48.43)

    smooth_hz: float = 4.0  # Hz: the joints in poses.json/csv/bvh low-pass filtered over the sequence at this cut-off (smooth.smooth_joints: a zero-lag second-order Butterworth, fourth order in effect; 0 = the fit's own joints; a cut-off at or over fps / 2 filters nothing). Chosen on 30 fps clips (the routine, cmu_05_06's cartwheel): see docs/measurements.md
    smooth_median: float = 0.1  # s: ... after a running median this wide (3 frames at 30 fps; none below 15 fps), which takes out single-frame outliers before they are spread
    smooth_jump_speed: float = 6.0  # m/s: ... leaving out a run's first or last frame whose pose jumps this fast (the joints' mean move) to the one the next frames keep (smooth.end_jumps: a clip's calibration pose; the CMU clips' motion reaches 3.9 m/s at 10 fps, 3.3 at 30, their first frames' calibration pose 11). Applied to every jump, not only the ends, it split cmu_05_06's cartwheel where the fit jumps into a wrong pose (19 m/s) and lost most of the filter's gain there (117.1 -> 115.6 mm, where the ends alone give 94.9)
    smooth_outlier: float = 0.1  # m: ... and a frame whose joints lie on average further than this (and smooth_outlier_ratio times the run's median) from the filtered trajectory taken for a misfit: its joints interpolated from the frames around it, the run filtered again (0 = off; smooth.smooth_joints). Chosen on 30 fps clips: cmu_05_06's cartwheel 94.9 -> 91.4 mm with 0.05-0.15 alike, the routine unchanged; then 0.1, the middle: the 420 frames at 10 fps unchanged (0.05: 39.78 -> 40.51), the held-out bodies at 10 fps 47.60 -> 43.41 (0.08: 44.13, 0.15: 47.60)
    smooth_outlier_ratio: float = 3.0  # ... times the run's median distance from the filtered trajectory (4: the cartwheel 93.4 mm)

# --- bench ----------------------------------------------------------------
@dataclass(frozen=True)
class BenchParams:
    clips: str = "cmu_05_06,cmu_131_03,cmu_55_01"  # the three CMU takes of shared/data: three subjects, three skeleton styles
    frames: int = 10  # frames per clip and resolution: a median and a 90th percentile in minutes on 2 cores
    start: int = 0  # first frame of each clip (at the synth frame rate)
    voxel_sizes: str = "0.02,0.01"  # the two benchmark resolutions (m): 2 cm and the paper-like 1 cm
    methods: str = "paper,improved,baseline"  # fit methods compared side by side
    peers: bool = True  # also time kimimaro's TEASAR and scikit-image's skeletonize on the same volumes
    tip_radius: float = 0.1  # a body tip counts as found by a skeleton end within 10 cm of it


# --- viewer ---------------------------------------------------------------
@dataclass(frozen=True)
class SceneParams:
    max_voxels: int = 6000  # coarse shell voxels kept per frame: keeps frame changes quick and the page small (<= ~0.1 MB a frame with the surface)
    max_faces: int = 6000  # decimated surface triangles per frame, for the same reason
    decimals: int = 4  # scene coordinates rounded to 0.1 mm: far below any voxel size, keeps the JSON small


@dataclass(frozen=True)
class ViewerParams:
    port: int = 8000  # local port of 'reebpose view' (127.0.0.1 only); 0 = any free port


# --- synth ----------------------------------------------------------------
@dataclass(frozen=True)
class SynthParams:
    fps: float = 30.0  # studio rate; the CMU clips (120 fps) are resampled to it
    cameras: int = 8  # a ring of 8 cameras, as in common multi-view studios
    width: int = 640
    height: int = 480
    voxel_size: float = 0.01  # 1 cm, the benchmark resolution
    body: str = "default"  # an anny body shape of reebpose.synth.body.BODIES: default (1.63 m), tall_heavy (1.85 m), short_slim (1.41 m) or heavy (1.74 m, 84 kg); or anny phenotype values, e.g. proportions=0.1+weight=0.7 (synth.body.body_phenotype)
    ring_clearance: float = 2.5  # metres from the capture volume's half-diagonal to the camera ring
    camera_height: float = 2.0  # metres: cameras slightly above head height, looking down at the volume centre
    volume_margin: float = 0.15  # metres of free space around the body's furthest reach in the capture volume
    conservative_silhouettes: bool = True  # a pixel partly covered by the body is person (as matting keeps edges)
    align_hip_offsets: bool = False  # True lays LHipJoint/RHipJoint along the actor's: swings anny's thighs into each other
    write_meshes: bool = True  # also write meshes/NNNNNN.ply (the posed body) and body_voxels/ (its exact voxels)
    color: bool = False  # also write shaded colour images/CAM/NNNNNN.png and clean plates backgrounds/CAM.png (synth.shade)


@dataclass(frozen=True)
class ShadeParams:
    supersample: int = 2  # render s x s samples per pixel and box-filter: edge pixels blend body and room as a lens does
    light_azimuth_deg: float = 35.0  # key light direction around z (0 = from +x), a studio's main lamp off to one side
    light_elevation_deg: float = 60.0  # key light height above the horizon: high enough that the body's shadow stays near its feet
    ambient: float = 0.55  # share of the light that comes from everywhere (bounced off walls): shadows are never black
    key: float = 0.5  # strength of the key light (Lambert); ambient + key ~ 1 keeps the albedos' brightness
    shadow_opacity: float = 0.6  # share of the key light the body blocks on the floor (an area lamp: a partial shadow)
    shadow_blur: float = 0.05  # metres: the penumbra's softness (Gaussian sigma on the floor)
    noise_sigma: float = 2.5  # grey levels of sensor noise per channel, independent in every frame and the plate
    gain_jitter: float = 0.04  # per-camera, per-channel gain spread (white balance), the same in frames and plate
    room_half_size: float = 6.0  # metres from the volume centre to the walls: the cameras stand inside the room
    ceiling: float = 3.2  # metres
    seed: int = 0  # the room's texture and the noise
