"""Contextual processing: what OCR read, matched against the directory of occupants.

A read and every occupant's name (with and without the title) and plate text are put in a
canonical form, compared by an edit distance that charges little for the confusions OCR makes
(I/1, O/0, ...), scored 0-1, and the best occupant is a match, ambiguous or unknown. Pure: no
I/O, no OCR, no ``navigation``. The rules are described in ``docs/vision.md``::

    directory = Directory([Occupant("Álvaro Muñoz", "Dr.", "2.01", "DR. ÁLVARO MUÑOZ")])
    directory.match("DR ÁLVAR0 MUÑ0Z")   # Match(kind='match', room='2.01', score=0.97, ...)
"""

import unicodedata
from collections.abc import Iterable
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from vision.errors import DirectoryError

__all__ = [
    "CONFUSIONS",
    "TITLES",
    "Candidate",
    "Directory",
    "Match",
    "MatchKind",
    "Occupant",
    "canonical",
    "distance",
]

TITLES = (
    "DR",
    "DRA",
    "ING",
    "INGA",
    "PROF",
    "PROFA",
    "LIC",
    "LICDA",
    "SR",
    "SRA",
    "SRTA",
    "DNA",
    "DON",
    "DONA",
    "ARQ",
    "MTRO",
    "MTRA",
    "PHD",
)
# (pair, cost): shapes OCR confuses
CONFUSIONS: tuple[tuple[str, float], ...] = (
    *((p, 0.25) for p in ("I1", "O0", "S5", "B8", "Z2", "G6", "T7", "A4")),
    *((p, 0.5) for p in ("DO", "D0", "QO", "CG", "UV", "EF", "MN", "HN", "PR")),
)
_SPACE_COST = 0.25
_AS_I = {"|": "I", "!": "I", "¡": "I"}


def canonical(text: str) -> str:
    """The canonical form of a name or a read (the rule in ``docs/vision.md``).

    Args:
        text: any text.

    Returns:
        Upper case A-Z, digits and single spaces; "" when nothing is left.

    Example::

        >>> canonical("Dr. Álvaro  Muñoz")
        'DR ALVARO MUNOZ'
        >>> canonical("PROF. lÑIGO |BAÑEZ")
        'PROF INIGO IBANEZ'
    """
    decomposed = unicodedata.normalize("NFKD", text)
    letters = "".join(c for c in decomposed if not unicodedata.combining(c))
    upper = sum(c.isupper() for c in letters)
    lower = sum(c.islower() for c in letters)
    out = []
    for c in letters:
        if c in _AS_I or (c == "l" and upper > lower):
            c = "I"
        c = c.upper()
        out.append(c if c.isalnum() else " ")
    return " ".join("".join(out).split())


class _Costs:
    """Substitution, insertion and deletion costs over an alphabet, as numpy tables."""

    def __init__(self, alphabet: Iterable[str]) -> None:
        chars = sorted(set(alphabet) | set("ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789 "))
        self.index = {c: i for i, c in enumerate(chars)}
        n = len(chars) + 1  # the last one: any character not in the alphabet
        self.unknown = n - 1
        sub = np.ones((n, n))
        np.fill_diagonal(sub, 0.0)
        sub[self.unknown, self.unknown] = 1.0
        for pair, cost in CONFUSIONS:
            a, b = self.index[pair[0]], self.index[pair[1]]
            sub[a, b] = sub[b, a] = cost
        space = self.index[" "]
        sub[space, :] = sub[:, space] = 1.0
        sub[space, space] = 0.0
        self.sub = sub
        self.indel = np.ones(n)
        self.indel[space] = _SPACE_COST

    def encode(self, text: str) -> np.ndarray:
        """A text as indices into the cost tables.

        Args:
            text: a canonical text.

        Returns:
            (len(text),) intp; characters not in the alphabet get the last index.
        """
        return np.array([self.index.get(c, self.unknown) for c in text], np.intp)

    def distances(self, query: str, forms: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """Weighted edit distances from a query to many encoded forms at once.

        One dynamic-programming row per query character, for all forms together.

        Args:
            query: the canonical read.
            forms: (F, L) intp encoded forms, padded.
            lengths: (F,) their true lengths.

        Returns:
            (F,) float64 distances.
        """
        q = self.encode(query)
        f_count, width = forms.shape
        ins = self.indel[forms]  # (F, L): inserting each form character
        cum = np.zeros((f_count, width + 1))
        np.cumsum(ins, axis=1, out=cum[:, 1:])
        prev = cum.copy()  # D[0][j]: insert the first j characters
        for qi in q:
            d = self.indel[qi]
            cur = np.empty_like(prev)
            cur[:, 0] = prev[:, 0] + d
            np.minimum(prev[:, :-1] + self.sub[qi][forms], prev[:, 1:] + d, out=cur[:, 1:])
            # insertions: D[i][j] = min over k <= j of X[k] + cum[j] - cum[k]
            cur = cum + np.minimum.accumulate(cur - cum, axis=1)
            prev = cur
        return prev[np.arange(f_count), lengths]


def distance(a: str, b: str) -> float:
    """The weighted edit distance between the canonical forms of two texts.

    Args:
        a, b: any texts.

    Returns:
        The distance in edit units (1 a letter, less for the confusions OCR makes).

    Example::

        >>> distance("ALVARO", "ALVAR0")
        0.25
    """
    ca, cb = canonical(a), canonical(b)
    costs = _Costs(ca + cb)
    forms = costs.encode(cb)[None, :] if cb else np.zeros((1, 1), np.intp)
    return float(costs.distances(ca, forms, np.array([len(cb)]))[0])


@dataclass(frozen=True)
class Occupant:
    """A person in the directory.

    Attributes:
        name: the name as written ("Álvaro Muñoz").
        title: the title ("Dr."; "" for none).
        room: the room ("2.01").
        plate_text: the text on the door's plate ("DR. ÁLVARO MUÑOZ"; "" if unknown).
    """

    name: str
    title: str
    room: str
    plate_text: str = ""


class MatchKind(StrEnum):
    """What a read matched: one occupant, several too close to call, or none."""

    MATCH = "match"
    AMBIGUOUS = "ambiguous"
    UNKNOWN = "unknown"


@dataclass(frozen=True)
class Candidate:
    """An occupant the read might be.

    Attributes:
        occupant: the occupant.
        score: 1 - distance / the longer canonical form's length, 0..1.
        distance: the weighted edit distance of the read from the occupant's nearest form.
    """

    occupant: Occupant
    score: float
    distance: float


@dataclass(frozen=True)
class Match:
    """The result of matching a read against the directory.

    Attributes:
        kind: "match", "ambiguous" or "unknown".
        person: the occupant for a match, else None.
        room: the room for a match, else None.
        score: the best candidate's score, 0..1 (0 with no candidates).
        candidates: the best few, best first (for "ambiguous": the ones too close to call).
        text: the read that was matched.
    """

    kind: MatchKind
    person: Occupant | None
    room: str | None
    score: float
    candidates: tuple[Candidate, ...]
    text: str


class Directory:
    """The occupants of a building, to match OCR reads against.

    Args:
        occupants: :class:`Occupant` records, or (name, title, room, plate_text) tuples.
        accept: the lowest score that can be a match.
        margin: how many edit units the best must beat every other occupant by to be a match.
        titles: the titles a read may begin with (the directory's own are added).

    Raises:
        DirectoryError: no occupants, an occupant without a name or a room, or thresholds out
            of range.
    """

    def __init__(
        self,
        occupants: Iterable[Occupant | tuple[str, str, str, str]],
        accept: float = 0.75,
        margin: float = 0.5,
        titles: Iterable[str] = TITLES,
    ) -> None:
        people = []
        for i, o in enumerate(occupants):
            if not isinstance(o, Occupant):
                try:
                    o = Occupant(*o)
                except TypeError as err:
                    raise DirectoryError(
                        f"occupant {i} = {o!r}; give (name, title, room, plate_text)"
                    ) from err
            if not canonical(o.name) or not o.room.strip():
                raise DirectoryError(f"occupant {i} = {o!r} needs a name and a room")
            people.append(o)
        if not people:
            raise DirectoryError("the directory is empty; give at least one occupant")
        if not 0 < accept <= 1 or margin < 0:
            raise DirectoryError(
                f"accept = {accept} must be in (0, 1] and margin = {margin} must be >= 0"
            )
        self.occupants = tuple(people)
        self.accept = accept
        self.margin = margin
        self.titles = frozenset(canonical(t) for t in titles) | {
            canonical(o.title) for o in people if canonical(o.title)
        }
        # every form of every occupant: (occupant index, canonical text, without a title)
        forms: dict[tuple[int, str], bool] = {}
        for k, o in enumerate(people):
            plate = canonical(o.plate_text)
            head, _, rest = plate.partition(" ")
            bare = [canonical(o.name), rest if rest and head in self.titles else plate]
            titled = [canonical(f"{o.title} {o.name}"), plate]
            for f in titled:
                if f:
                    forms[(k, f)] = False
            for f in bare:
                if f:
                    forms[(k, f)] = True
        alphabet = "".join(f for _, f in forms) + "".join(self.titles)
        self._costs = _Costs(alphabet)
        self._owner = np.array([k for k, _ in forms])
        self._bare = np.array(list(forms.values()))
        self._len = np.array([len(f) for _, f in forms])
        self._forms = np.zeros((len(forms), int(self._len.max())), np.intp)
        for r, (_, f) in enumerate(forms):
            self._forms[r, : len(f)] = self._costs.encode(f)
        self._titles = sorted(self.titles)
        self._title_forms = np.zeros((len(self._titles), max(map(len, self._titles))), np.intp)
        for r, t in enumerate(self._titles):
            self._title_forms[r, : len(t)] = self._costs.encode(t)
        self._title_len = np.array([len(t) for t in self._titles])

    def __len__(self) -> int:
        return len(self.occupants)

    def _strip_title(self, query: str) -> str | None:
        """The read without its leading title, or None if it does not begin with one."""
        head, _, rest = query.partition(" ")
        if not rest:
            return None
        if head in self.titles:
            return rest
        if len(head) >= 2:
            d = self._costs.distances(head, self._title_forms, self._title_len)
            if d.min() <= 0.5:
                return rest
        return None

    def scores(self, text: str) -> list[Candidate]:
        """Every occupant with its score for a read, best first.

        Args:
            text: what OCR read.

        Returns:
            One :class:`Candidate` per occupant, by score (highest first), then by distance.
        """
        query = canonical(text)
        stripped = self._strip_title(query)
        if stripped is not None:
            query, rows = stripped, self._bare
        else:
            rows = np.ones(len(self._owner), bool)
        d = self._costs.distances(query, self._forms[rows], self._len[rows])
        lengths = np.maximum(self._len[rows], len(query))
        score = 1.0 - d / np.maximum(lengths, 1)
        best: dict[int, tuple[float, float]] = {}
        for k, s, dist in zip(self._owner[rows], score, d, strict=True):
            if int(k) not in best or s > best[int(k)][0]:
                best[int(k)] = (float(s), float(dist))
        out = [Candidate(self.occupants[k], max(0.0, s), dist) for k, (s, dist) in best.items()]
        out.sort(key=lambda c: (-c.score, c.distance))
        return out

    def match(self, text: str, top: int = 5) -> Match:
        """Match a read against the directory (the rule in ``docs/vision.md``).

        Args:
            text: what OCR read.
            top: how many candidates to return at most.

        Returns:
            A :class:`Match`: "match" with the person and room, or "ambiguous" or "unknown" with
            the candidates.
        """
        cands = self.scores(text)
        best = cands[0]
        if not canonical(text) or best.score < self.accept:
            return Match(MatchKind.UNKNOWN, None, None, best.score, tuple(cands[:top]), text)
        rivals = [
            c
            for c in cands[1:]
            if c.score >= self.accept and c.distance - best.distance < self.margin
        ]
        if rivals:
            close = (best, *rivals)[: max(top, 2)]
            return Match(MatchKind.AMBIGUOUS, None, None, best.score, close, text)
        return Match(
            MatchKind.MATCH, best.occupant, best.occupant.room, best.score, tuple(cands[:top]), text
        )
