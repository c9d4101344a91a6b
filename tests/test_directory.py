"""Tests of the contextual processing: OCR reads matched against the directory of occupants.

Expected distances and scores are worked out by hand from the costs in vision/directory.py:
1 for a letter inserted, deleted or replaced, 0.25 for I/1, O/0 (and the other digit-letter
pairs) and for a space, 0.5 for D/O and the other letter pairs; score = 1 - distance / the
length of the longer canonical form.
"""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navigation.world import default_world
from vision.directory import (
    Directory,
    Match,
    MatchKind,
    Occupant,
    canonical,
    distance,
)
from vision.errors import DirectoryError

OFFICE = [
    Occupant("Álvaro Muñoz", "Dr.", "2.01", "DR. ÁLVARO MUÑOZ"),
    Occupant("María Núñez", "Ing.", "2.02", "ING. MARÍA NÚÑEZ"),
    Occupant("Iñigo Ibáñez", "Prof.", "2.03", "PROF. IÑIGO IBÁÑEZ"),
    Occupant("Sofía Peña", "Lic.", "2.04", "LIC. SOFÍA PEÑA"),
]


@pytest.fixture(scope="module")
def office() -> Directory:
    return Directory(OFFICE)


# --- canonical form and distance -------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "form"),
    [
        ("DR. ÁLVARO MUÑOZ", "DR ALVARO MUNOZ"),
        ("dr. álvaro muñoz", "DR ALVARO MUNOZ"),
        ("DR.ÁLVARO   MUÑOZ ", "DR ALVARO MUNOZ"),
        ("PROF. |ÑIGO !BÁÑEZ", "PROF INIGO IBANEZ"),
        ("PROF. lÑIGO IBÁÑEZ", "PROF INIGO IBANEZ"),  # l in an upper-case read is an I
        ("Lucía Alba", "LUCIA ALBA"),  # ... but not in a lower-case one
        ("¡ÑIGO", "INIGO"),
        ("AGÜERO", "AGUERO"),
        ("GARCÍA-LÓPEZ", "GARCIA LOPEZ"),
        ("", ""),
        (" . , ", ""),
    ],
)
def test_canonical(text, form):
    assert canonical(text) == form


@pytest.mark.parametrize(
    ("a", "b", "d"),
    [
        ("ALVARO", "ALVARO", 0.0),
        ("ALVARO", "ALVAR0", 0.25),  # O/0
        ("IBANEZ", "1BANEZ", 0.25),  # I/1
        ("MUÑOZ", "MUNOZ", 0.0),  # accents are free
        ("DR. ALVARO", "DR ALVARO", 0.0),  # dots are free
        ("ALVAROMUNOZ", "ALVARO MUNOZ", 0.25),  # a space
        ("BRIONES", "BRI0NE5", 0.5),  # O/0 and S/5
        ("ROCIO", "ROCID", 0.5),  # O/D
        ("GOMEZ", "GOMES", 1.0),  # Z/S is no known confusion
        ("PENA", "PEA", 1.0),
        ("ABC", "", 3.0),
        ("", "", 0.0),
    ],
)
def test_distance(a, b, d):
    assert distance(a, b) == pytest.approx(d)
    assert distance(b, a) == pytest.approx(d)


# --- the thesis's confusions, by hand ---------------------------------------------------------


@pytest.mark.parametrize(
    ("read", "room", "score"),
    [
        ("DR. ALVARO MUNOZ", "2.01", 1.0),
        ("DR ÁLVAR0 MUÑ0Z", "2.01", 1 - 0.5 / 12),  # ALVAR0 MUN0Z vs ALVARO MUNOZ
        ("PROF. 1ÑIGO IBAÑEZ", "2.03", 1 - 0.25 / 12),  # 1NIGO IBANEZ vs INIGO IBANEZ
        ("ING MARIA NUNEZ", "2.02", 1.0),
        ("LIC. SOFIAPENA", "2.04", 1 - 0.25 / 10),  # SOFIAPENA vs SOFIA PENA: a space
        ("ÁLVARO MUÑOZ", "2.01", 1.0),  # no title
        ("PROF. ÁLVARO MUÑOZ", "2.01", 1.0),  # the wrong title
        ("0R. ALVARO MUNOZ", "2.01", 1.0),  # a misread title is still a title
        ("Dr. Álvaro Muñoz", "2.01", 1.0),  # mixed case
        ("DR. ALVARO MUNOS", "2.01", 1 - 1 / 12),  # one wrong letter
    ],
)
def test_confusions_match(office, read, room, score):
    m = office.match(read)
    assert m.kind is MatchKind.MATCH
    assert m.kind == "match"
    assert m.room == room
    assert m.person.room == room
    assert m.score == pytest.approx(score)
    assert m.candidates[0].occupant is m.person
    assert m.text == read


def test_a_read_stuck_to_its_title_matches_the_plate(office):
    # the dot still separates the title: LIC stripped, SOFIAPENA vs SOFIA PENA, 0.25 of 10
    assert canonical("LIC.SOFIAPENA") == "LIC SOFIAPENA"
    assert office.match("LIC.SOFIAPENA").score == pytest.approx(0.975)
    # with no dot the title cannot be told apart: LICSOFIA PENA vs the plate LIC SOFIA PENA
    m = office.match("LICSOFIA PENA")
    assert m.room == "2.04"
    assert m.score == pytest.approx(1 - 0.25 / 14)


def test_a_name_not_in_the_directory_is_unknown(office):
    m = office.match("DR. CARLOS GÓMEZ")
    assert m.kind is MatchKind.UNKNOWN
    assert m.person is None and m.room is None
    assert m.score < 0.75
    assert len(m.candidates) == 4
    scores = [c.score for c in m.candidates]
    assert scores == sorted(scores, reverse=True)
    assert m.score == scores[0]


@pytest.mark.parametrize("read", ["", "   ", ".", "M. M MO", "ÁLVARO"])
def test_garbage_and_fragments_are_unknown(office, read):
    assert office.match(read).kind is MatchKind.UNKNOWN


def test_two_similar_names_are_ambiguous():
    d = Directory(
        [
            Occupant("Juan Pérez", "Dr.", "1.01", "DR. JUAN PÉREZ"),
            Occupant("Juan Peres", "Dr.", "1.02", "DR. JUAN PERES"),
            Occupant("Ana Gómez", "", "1.03", "ANA GÓMEZ"),
        ]
    )
    m = d.match("DR. JUAN PERE")  # one letter from both
    assert m.kind is MatchKind.AMBIGUOUS
    assert m.person is None and m.room is None
    assert {c.occupant.room for c in m.candidates} == {"1.01", "1.02"}
    assert m.score == pytest.approx(1 - 1 / 10)
    # an exact read is a whole edit closer to one of them: a match
    exact = d.match("DR. JUAN PÉREZ")
    assert (exact.kind, exact.room, exact.score) == (MatchKind.MATCH, "1.01", 1.0)
    assert exact.candidates[1].distance == pytest.approx(1.0)


def test_the_same_name_in_two_rooms_is_ambiguous():
    d = Directory([("Luis Mora", "", "1.01", ""), ("Luis Mora", "", "4.10", "")])
    m = d.match("LUIS MORA")
    assert m.kind is MatchKind.AMBIGUOUS
    assert [c.score for c in m.candidates] == [1.0, 1.0]


def test_thresholds_are_the_callers(office):
    strict = Directory(OFFICE, accept=0.99)
    assert strict.match("DR ÁLVAR0 MUÑ0Z").kind is MatchKind.UNKNOWN
    assert office.match("DR ÁLVAR0 MUÑ0Z").kind is MatchKind.MATCH
    wide = Directory([*OFFICE, Occupant("Álvaro Muñiz", "", "2.09", "")], margin=2.0)
    assert wide.match("ÁLVARO MUÑOZ").kind is MatchKind.AMBIGUOUS  # MUNIZ is 1 edit away
    assert Directory([*OFFICE, Occupant("Álvaro Muñiz", "", "2.09", "")]).match(
        "ÁLVARO MUÑOZ"
    ).room == ("2.01")


def test_match_is_frozen(office):
    m = office.match("DR. ALVARO MUNOZ")
    assert isinstance(m, Match)
    with pytest.raises(AttributeError):
        m.room = "9.99"


# --- bad directories --------------------------------------------------------------------------


def test_empty_directory_is_an_error():
    with pytest.raises(DirectoryError, match="empty"):
        Directory([])


@pytest.mark.parametrize(
    "entry",
    [Occupant("", "Dr.", "2.01"), Occupant("...", "", "2.01"), Occupant("Ana Gómez", "", " ")],
)
def test_an_occupant_needs_a_name_and_a_room(entry):
    with pytest.raises(DirectoryError, match="needs a name and a room"):
        Directory([entry])


def test_a_malformed_record_is_an_error():
    with pytest.raises(DirectoryError, match=r"occupant 1 = .*\(name, title, room, plate_text\)"):
        Directory([("Ana Gómez", "", "1.01", ""), ("just a name", "", "", "", "extra")])


@pytest.mark.parametrize(("accept", "margin"), [(0.0, 0.5), (1.5, 0.5), (0.75, -1.0)])
def test_thresholds_out_of_range_are_an_error(accept, margin):
    with pytest.raises(DirectoryError, match="accept"):
        Directory(OFFICE, accept=accept, margin=margin)


# --- from the map ------------------------------------------------------------------------------


def test_a_directory_from_the_default_world():
    """The caller (navigation) turns its map into records; every plate matches its person."""
    world = default_world()
    plates = {d.room: d.plate.text for d in world.doors if d.plate is not None}
    d = Directory([Occupant(p.name, p.title, p.room, plates.get(p.room, "")) for p in world.people])
    for person in world.people:
        m = d.match(plates[person.room])
        assert (m.kind, m.room, m.score) == (MatchKind.MATCH, person.room, 1.0)
        assert m.person.name == person.name


# --- properties -----------------------------------------------------------------------------

# words that are pairwise at least one whole edit apart, so that two people never tie
FIRST = ("Álvaro", "María", "Iñigo", "Sofía", "Rocío", "Julián", "Inés", "Tomás", "Elena", "Ana")
LAST = ("Muñoz", "Núñez", "Ibáñez", "Peña", "Castaño", "Agüero", "Zúñiga", "Oñate", "Ríos", "Gil")
TITLE = ("", "Dr.", "Dra.", "Ing.", "Prof.", "Lic.")


def test_the_word_pools_are_far_apart():
    for pool in (FIRST, LAST):
        for i, a in enumerate(pool):
            for b in pool[i + 1 :]:
                assert distance(a, b) >= 1.0, (a, b)


people = st.lists(
    st.tuples(st.sampled_from(FIRST), st.sampled_from(LAST), st.sampled_from(TITLE)),
    min_size=1,
    max_size=12,
    unique_by=lambda p: (p[0], p[1]),
)


@settings(max_examples=60, deadline=None)
@given(people)
def test_an_exact_plate_always_matches_its_own_person_best(entries):
    occupants = [
        Occupant(f"{n} {s}", t, f"R{i}", f"{t} {n} {s}".strip().upper())
        for i, (n, s, t) in enumerate(entries)
    ]
    d = Directory(occupants)
    for o in occupants:
        m = d.match(o.plate_text)
        assert m.kind is MatchKind.MATCH
        assert m.person == o
        assert m.score == 1.0
        assert all(c.score < 1.0 for c in m.candidates[1:])


@given(st.text(max_size=40))
def test_canonical_is_idempotent(text):
    assert canonical(canonical(text)) == canonical(text)


@settings(max_examples=60)
@given(
    st.text(alphabet="ABCDEIOS015 .Ñ", max_size=12), st.text(alphabet="ABCDEIOS015 .Ñ", max_size=12)
)
def test_distance_is_symmetric_and_zero_only_between_equal_forms(a, b):
    d = distance(a, b)
    assert d == pytest.approx(distance(b, a))
    assert (d == 0) == (canonical(a) == canonical(b))
