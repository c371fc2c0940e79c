"""The language functions: parse, check (Psi), describe (Omega), answer, families, and their located errors."""

import subprocess

import pytest

import hal
from conftest import ROOT, snapshot

# ---------------------------------------------------------------- located errors


@pytest.mark.parametrize(
    "name, text",
    [
        ("unknown_word_crimsn", "Is there a crimsn ball?"),
        ("unknown_word_bals", "Are there any red bals?"),
        ("unknown_relation_lefft", "There is a red ball; are there any cubes lefft of it?"),
        ("two_colours", "Is there a red blue ball?"),
        ("dangling_it", "Are there any cubes left of it?"),
        ("several_problems", "Is there a crimsn bal left of it?"),
        ("missing_noun", "Is there a red?"),
        ("empty_instruction", ""),
    ],
)
def test_instruction_errors_are_the_located_diagnostics(name, text):
    """The exception's message is the Rust diagnostic, exactly as its snapshot test renders it."""
    with pytest.raises(hal.InstructionError) as e:
        hal.parse(text)
    assert str(e.value) == snapshot(name)
    assert isinstance(e.value, ValueError) and isinstance(e.value, hal.HalError)


@pytest.mark.parametrize(
    "name, text",
    [
        (
            "scene_unknown_colour",
            '{"objects":[\n  {"color":"reed","shape":"sphere","size":"large","material":"rubber","position":[0,0,0.13]}\n]}',
        ),
        (
            "scene_missing_shape",
            '{"objects":[\n  {"color":"red","size":"large","material":"rubber","position":[0,0,0.13]}\n]}',
        ),
    ],
)
def test_scene_errors_are_the_located_diagnostics(name, text):
    with pytest.raises(hal.SceneError) as e:
        hal.Scene.from_json(text)
    assert str(e.value) == snapshot(name)
    # the same through any function that takes a scene
    with pytest.raises(hal.SceneError) as e2:
        hal.check(text, "Is there a ball?")
    assert str(e2.value) == snapshot(name)


@pytest.mark.parametrize(
    "name, text",
    [
        ("family_unknown_base", "family bad\nuse clever\n"),
        ("family_unknown_slot_type", "family bad\nuse clevr\nslot C: colour\n"),
    ],
)
def test_family_errors_are_the_located_diagnostics(name, text):
    with pytest.raises(hal.FamilyError) as e:
        hal.Family.parse(text, name="bad.family")
    assert str(e.value) == snapshot(name)


def test_an_error_matches_what_the_cli_prints(cli):
    """The CLI's stderr carries the same diagnostic block as the exception."""
    out = subprocess.run([cli, "parse", "Is there a crimsn ball?"], capture_output=True, text=True)
    assert out.returncode != 0
    with pytest.raises(hal.InstructionError) as e:
        hal.parse("Is there a crimsn ball?")
    # the CLI prefixes the report with its own header line; the located part is identical
    located = str(e.value).split("\n", 2)[2]
    assert located in out.stderr, out.stderr


def test_a_scene_dict_error_names_the_field_and_line(scene_dict):
    scene_dict["objects"][2]["color"] = "crimson"
    with pytest.raises(hal.SceneError) as e:
        hal.describe(scene_dict)
    msg = str(e.value)
    assert "unknown color `crimson`" in msg
    assert "╭─[scene:" in msg and '"crimson"' in msg  # the line of the dict's JSON, underlined
    assert e.value.summary.startswith("invalid scene: unknown color `crimson`")


def test_a_scene_of_the_wrong_type_is_refused():
    with pytest.raises(hal.SceneError, match="a scene is a hal.Scene, a dict or JSON text, not int"):
        hal.check(3, "Is there a ball?")


def test_no_answer_underlines_the_words(scene_dict):
    with pytest.raises(hal.NoAnswerError) as e:
        hal.answer(scene_dict, "What color is the ball?")
    msg = str(e.value)
    assert "the question has no answer on this scene" in msg
    assert "`the ball` must name exactly one object, but 5 match" in msg
    assert "╭─[question:1:15]" in msg and "5 objects match" in msg


def test_unknown_family_and_split_names():
    with pytest.raises(hal.FamilyError, match="unknown family `clevr_standrd`"):
        hal.Family.shipped("clevr_standrd")
    with pytest.raises(hal.FamilyError, match="unknown split `halves`"):
        hal.Family("clevr_standard").split("halves")
    with pytest.raises(hal.EnvError, match="unknown relation rule `cones`"):
        hal.check({"objects": []}, "Is there a ball?", rule="cones")


def test_a_family_file_that_breaks_an_assumption_is_located(scene_dict):
    scene_dict["objects"][0]["material"] = "metal"
    with pytest.raises(hal.SceneError) as e:
        hal.describe(scene_dict, family="clevr_standard")
    assert "assume" in str(e.value) and "clevr_standard.family" in str(e.value)


# ---------------------------------------------------------------- values


def test_parse_gives_the_program_the_cli_gives():
    p = hal.parse("There is a red ball; are there any matte cyan spheres right of it?")
    assert str(p) == (
        "scene | filter_color[red] | filter_shape[sphere] | unique | relate[right] "
        "| filter_color[cyan] | filter_material[rubber] | filter_shape[sphere] | exist"
    )
    assert repr(p).startswith("Program('scene | filter_color[red]")
    assert p.output_type == "bool" and len(p) == 9
    nodes = p.nodes()
    assert nodes[0]["function"] == "scene" and nodes[-1]["function"] == "exist"
    assert hal.Program.from_clevr(nodes) == p
    assert hal.Program.from_text(str(p)) == p
    assert hash(hal.Program.from_text(str(p))) == hash(p)
    # a paraphrase is the same program
    assert hal.parse("Is there a matte cyan sphere right of the red ball?") == hal.parse(
        "There is a red ball; are there any matte cyan spheres right of it?"
    )


def test_check_describe_answer_agree_with_the_readme(scene_dict):
    assert hal.check(scene_dict, "The red ball is left of the blue ball") is True
    assert hal.check(scene_dict, "The red ball is right of the blue ball") is False
    described = hal.describe(scene_dict, family="clevr_standard")
    assert len(described) == 80  # all 80 meanings apply to the five standard balls
    true = [t for t, v in described if v]
    assert true == [t for t, v in hal.describe(scene_dict, true_only=True)]
    for text in true:
        assert hal.check(scene_dict, text)
    assert hal.answer(scene_dict, "How many spheres are there?") == 5
    assert hal.answer(scene_dict, "Is there a cube?") is False
    assert hal.answer(scene_dict, "What color is the ball left of the blue ball?") == "red"


def test_custom_family_from_the_readme(scene_dict):
    fam = hal.Family.load(ROOT / "examples" / "custom.family")
    assert fam.verify() == len(fam)
    rows = hal.describe(scene_dict, family=fam, true_only=True)
    assert rows and all(v for _, v in rows)


def test_scene_round_trip(scene_dict):
    s = hal.Scene(scene_dict)
    assert len(s) == 5
    assert hal.Scene.from_json(s.to_json()) == s
    assert hal.Scene.from_dict(s.to_dict()) == s
    assert "large rubber red sphere" in repr(s)
    assert hal.Scene.load(ROOT / "examples" / "scene.json") == s


def test_family_expand_split():
    fam = hal.Family("clevr_standard")
    assert fam.name == "clevr_standard"
    assert len(fam.meanings()) == 80
    first = fam.expand(limit=3)
    assert len(first) == 3 and all(isinstance(p, hal.Program) for _, p in first)
    assert hal.parse(first[0][0], family=fam) == first[0][1]
    train, test = fam.split("systematic")
    assert train and test and not set(train) & set(test)
    # the paper's systematic split: no training text has "red" in its first half
    for t in train[:2000]:
        words = t.replace(";", " ").replace("?", " ").split()
        assert "red" not in [w.lower() for w in words[: len(words) // 2]]
    assert fam.split("standard", seed=1) != fam.split("standard", seed=2)
    assert set(hal.Family.shipped_names()) >= {"clevr", "clevr_standard", "clevr_diverse"}


def test_check_over_a_transition_says_which_object_moved_where(scene_dict):
    import copy

    after = copy.deepcopy(scene_dict)
    after["objects"][0]["position"][0] -= 0.2  # the red ball, to the left
    goal = "Push the red ball left of where it was"
    assert hal.check(after, goal, before=scene_dict) is True
    assert hal.check(after, "Push the red ball right of where it was", before=scene_dict) is False
    assert hal.check(after, "The blue ball is in front of where it was", before=scene_dict) is False
    assert hal.check(after, goal, before=scene_dict, threshold=0.5) is False
    # state statements read the later scene, with or without the one before
    assert hal.check(after, "The red ball is left of the blue ball", before=scene_dict) is True
    # the motion statements are a shipped family of their own
    assert len(hal.Family.shipped("clevr_motion").expand()) > 20
    with pytest.raises(hal.NoAnswerError) as e:
        hal.check(after, goal)
    assert "`where it was` is said of a transition" in str(e.value) and "before=" in str(e.value)
    fewer = copy.deepcopy(scene_dict)
    fewer["objects"].pop()
    with pytest.raises(hal.SceneError) as e:
        hal.check(after, goal, before=fewer)
    assert "a transition keeps its objects" in str(e.value)
