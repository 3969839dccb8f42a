//! IES LM-63 photometric files (`.ies`), our own reader: ANSI/IES LM-63-19 (*IES Standard
//! File Format for the Electronic Transfer of Photometric Data and Related Information*) and
//! the revisions before it, ANSI/IESNA LM-63-02, LM-63-95, LM-63-91 and LM-63-86.
//!
//! **Layout.** The first line names the revision; lines of `[KEYWORD] value` follow up to the
//! `TILT=` line; then numbers only:
//!
//! | first line | revision | the 2nd number of the ballast line |
//! |---|---|---|
//! | `IES:LM-63-2019` | LM-63-19 | file generation type (§5.13, Table 2): ignored |
//! | `IESNA:LM-63-2002` | LM-63-02 | ballast-lamp photometric factor |
//! | `IESNA:LM-63-1995` | LM-63-95 | ballast-lamp photometric factor |
//! | `IESNA91` (or `IESNA:LM-63-1991`) | LM-63-91 | ballast-lamp photometric factor |
//! | anything else | LM-63-86: each line up to `TILT=` a label | ballast-lamp photometric factor |
//!
//! (another `IESNA…` line is read as LM-63-02, another `IES:…` line as LM-63-19). Keywords are
//! all kept, known or not (user keywords start with `_`); `[MORE]` continues the keyword
//! before it; the keywords LM-63-19 requires (`[TEST]`, `[TESTLAB]`, `[ISSUEDATE]`,
//! `[MANUFAC]`) are not required here. The [`Photometry::description`] is `MANUFAC LUMCAT:
//! LUMINAIRE` of those present (LM-63-86: the first label line), at most 120 characters.
//!
//! **TILT.** `TILT=NONE`; `TILT=INCLUDE`: the tilt table follows, `<lamp-to-luminaire
//! geometry (1..3)> <number of tilt angles> <angles, ascending> <multiplying factors>`;
//! `TILT=<file>`: the same table in that file, found relative to the `.ies` file's
//! directory (at most its first MiB is read). The table is kept as [`Photometry::tilt`], not
//! applied to the candela values (the tilt depends on how the luminaire is mounted).
//!
//! **Numbers** are separated by white space and/or commas and wrap over lines anywhere (lines
//! end in CR LF, LF or CR). In order (the names are the `field` of the errors):
//!
//! | field | meaning | accepted |
//! |---|---|---|
//! | number of lamps | | whole, >= 1 |
//! | lumens per lamp | rated lamp flux, lm | > 0, or -1 = absolute photometry |
//! | candela multiplier | | > 0 |
//! | number of vertical angles | | whole, 2..=[`MAX_ANGLES`] |
//! | number of horizontal angles | | whole, 1..=[`MAX_ANGLES`] |
//! | photometric type | 1 = C, 2 = B, 3 = A | |
//! | units type | of the opening: 1 = feet, 2 = metres | |
//! | luminous opening width, length, height | below | finite |
//! | ballast factor | | > 0 |
//! | ballast-lamp photometric factor / file generation type | see the first table | > 0 / any |
//! | input watts | | >= 0 |
//! | vertical angle (each) | type C: `gamma` in [0, 180]; A, B: `V` in [-90, 90] | increasing |
//! | horizontal angle (each) | type C: `C` in [0, 360]; A, B: `H` in [-180, 180] | increasing |
//! | candela value (each) | per horizontal angle, at each vertical angle | >= 0 |
//!
//! Numbers after the last candela value are ignored (some files carry a trailing marker).
//!
//! **Candela.** Absolute intensity = value × candela multiplier × ballast factor ×
//! ballast-lamp photometric factor (LM-63-19: × 1, its field is the file generation type). For
//! relative photometry the values are for the lamps as rated: [`DeclaredFlux::lamp_lumens`] is
//! lumens per lamp × number of lamps (None for absolute photometry); IES gives no luminaire
//! flux or output ratio, so those stay None.
//!
//! **Symmetry** follows from the horizontal angles ([`Symmetry::of_ies_angles`]): type C one
//! angle → rotational, 0..90 → quadrant, 0..180 → about C0-C180, 90..270 → about C90-C270,
//! 0..360 → none (also 0 to less than 360, closed at 360 by the first column); types A and B:
//! from 0 → lateral, from a negative angle → none. The angles go to
//! [`Photometry::from_table`] as the file gives them; type C vertical ranges 0..90, 90..180
//! and 0..180 are all valid (dark outside).
//!
//! **Luminous opening** (LM-63-19 §5.11 Table 1, as LM-63-02): width along C90 (the 90-270
//! axis, `y`), length along C0 (0-180, `x`), height vertical (`z`), converted to metres (feet ×
//! 0.3048); a negative size marks a rounded shape, whose diameters are the absolute values.
//! Mapped to [`OpeningShape`] by the table of the private `opening` (LM-63-19's for every
//! revision, also where LM-63-95's older table read the same signs otherwise, e.g. `-d 0 -d`
//! there a sphere, here a vertical disc); the combinations LM-63-19 leaves undefined take the
//! nearest shape, most after LM-63-95 (e.g. `-d 0 0` a circle).
//!
//! **Errors** never panic: every malformed file is a [`PhotometryError::Field`] naming the
//! file, the line of the offending number (for a missing one, the line where the data ends)
//! and the field; a file of nothing but white space is [`PhotometryError::Format`]; a tilt
//! file that cannot be read is [`PhotometryError::Io`] naming it. Counts are checked against
//! [`MAX_ANGLES`] and [`MAX_TILT_PAIRS`] before anything is allocated, and tables only grow
//! with the numbers the file really holds.
//!
//! Not read: the LM-63-19 keyword contents beyond the description (`[LAMPPOSITION]`,
//! `[NEARFIELD]`, `[FLASHAREA]`, …), input watts (checked only), and Fortran exponents (`1D3`).

use std::io::Read;
use std::ops::RangeInclusive;
use std::path::{Path, PathBuf};

use super::{
    DeclaredFlux, LuminousOpening, OpeningShape, PhotometricType, Photometry, PhotometryError,
    Symmetry, TableError, TiltTable,
};

/// The most angles a file may list on one axis (vertical or horizontal).
pub const MAX_ANGLES: usize = 10_000;

/// The most (angle, factor) pairs a tilt table may hold.
pub const MAX_TILT_PAIRS: usize = 1_000;

/// The most lamps a file may declare.
const MAX_LAMPS: i64 = 1_000_000;

/// Metres per foot (units type 1).
const METRES_PER_FOOT: f64 = 0.3048;

/// The longest description kept, characters.
const DESCRIPTION_CHARS: usize = 120;

/// The most bytes read from a `TILT=<file>` (a tilt table is a few lines).
const MAX_TILT_FILE_BYTES: u64 = 1 << 20;

/// Reads an IES LM-63 file (see the module doc): `text` is the whole file, `path` names it in
/// errors and locates a `TILT=<file>`.
///
/// # Errors
/// [`PhotometryError::Field`] naming the line and the field of the first malformed value,
/// [`PhotometryError::Format`] for an empty file, [`PhotometryError::Io`] for an unreadable
/// tilt file.
pub fn parse(text: &str, path: &Path) -> Result<Photometry, PhotometryError> {
    let lines = super::split_lines(text);
    let header = read_header(&lines, path)?;
    let data_start = header.tilt_line; // 0-based index of the line after TILT=
    let mut numbers = Cursor::new(path, &lines[data_start..], data_start + 1, header.tilt_line);
    let tilt = match &header.tilt {
        TiltSpec::None => None,
        TiltSpec::Include => Some(read_tilt(&mut numbers)?),
        TiltSpec::File(name) => Some(read_tilt_file(path, name)?),
    };
    let block = read_block(&mut numbers, header.revision)?;
    let table = read_table(&mut numbers, &block)?;
    let symmetry = Symmetry::of_ies_angles(block.kind, &table.horizontal);
    let mut photometry = Photometry::from_table(
        block.kind,
        symmetry,
        &table.horizontal,
        &table.vertical,
        &table.candela,
    )
    .map_err(|e| table_error(path, e, &table))?;
    photometry.declared = DeclaredFlux {
        lamp_lumens: block.lumens_per_lamp.map(|l| l * block.lamps as f64),
        luminaire_lumens: None,
        light_output_ratio: None,
    };
    let [width, length, height] = block.opening;
    photometry.opening = opening(width, length, height, block.metres_per_unit);
    photometry.tilt = tilt;
    photometry.description = description(&header.keywords, &header.labels);
    Ok(photometry)
}

/// The LM-63 revision a file follows (module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Revision {
    Lm1986,
    Lm1991,
    Lm1995,
    Lm2002,
    Lm2019,
}

impl Revision {
    /// The revision the first line names, None when it names none (LM-63-86: a label).
    fn of_first_line(line: &str) -> Option<Revision> {
        let id: String = line
            .chars()
            .filter(|c| !c.is_whitespace())
            .collect::<String>()
            .to_ascii_uppercase();
        if id.starts_with("IES:") {
            return Some(Revision::Lm2019);
        }
        let rest = id.strip_prefix("IESNA")?;
        Some(if rest.contains("2019") {
            Revision::Lm2019
        } else if rest.contains("1995") {
            Revision::Lm1995
        } else if rest == "91" || rest.contains("1991") {
            Revision::Lm1991
        } else {
            Revision::Lm2002
        })
    }

    /// The name of the second number of the ballast line.
    fn lamp_factor_field(self) -> &'static str {
        match self {
            Revision::Lm2019 => "file generation type",
            _ => "ballast-lamp photometric factor",
        }
    }
}

/// Where the tilt table is.
enum TiltSpec {
    None,
    Include,
    File(String),
}

/// Everything before the numbers.
struct Header {
    revision: Revision,
    /// `(KEYWORD upper case, value)` in file order, `[MORE]` lines joined to their keyword.
    keywords: Vec<(String, String)>,
    /// Non-keyword lines before `TILT=` (LM-63-86 labels).
    labels: Vec<String>,
    tilt: TiltSpec,
    /// 1-based line number of the `TILT=` line.
    tilt_line: usize,
}

/// Reads the revision line, the keywords and the `TILT=` line.
fn read_header(lines: &[&str], path: &Path) -> Result<Header, PhotometryError> {
    let Some(first) = lines.iter().position(|l| !strip_bom(l).trim().is_empty()) else {
        return Err(PhotometryError::Format {
            path: path.to_path_buf(),
            reason: "the file is empty".into(),
        });
    };
    let (revision, start) = match Revision::of_first_line(strip_bom(lines[first])) {
        Some(r) => (r, first + 1),
        None => (Revision::Lm1986, first),
    };
    let mut keywords: Vec<(String, String)> = Vec::new();
    let mut labels = Vec::new();
    for (i, raw) in lines.iter().enumerate().skip(start) {
        let line = strip_bom(raw).trim();
        if let Some(value) = tilt_value(line) {
            let tilt = if value.eq_ignore_ascii_case("NONE") {
                TiltSpec::None
            } else if value.eq_ignore_ascii_case("INCLUDE") {
                TiltSpec::Include
            } else if value.is_empty() {
                return Err(field_error(
                    path,
                    i + 1,
                    "TILT",
                    "no value: expected TILT=NONE, TILT=INCLUDE or TILT=<file>",
                ));
            } else {
                TiltSpec::File(value.to_string())
            };
            return Ok(Header {
                revision,
                keywords,
                labels,
                tilt,
                tilt_line: i + 1,
            });
        }
        match keyword(line) {
            Some((key, value)) if key == "MORE" => match keywords.last_mut() {
                Some((_, previous)) => {
                    previous.push(' ');
                    previous.push_str(&value);
                }
                None => labels.push(value),
            },
            Some(pair) => keywords.push(pair),
            None if !line.is_empty() => labels.push(line.to_string()),
            None => {}
        }
    }
    Err(field_error(
        path,
        lines.len(),
        "TILT",
        "the file ends without a TILT= line (TILT=NONE, TILT=INCLUDE or TILT=<file>)",
    ))
}

/// The value of a `TILT=` line (trimmed), None for any other line.
fn tilt_value(line: &str) -> Option<&str> {
    let head = line.get(..4)?;
    if !head.eq_ignore_ascii_case("TILT") {
        return None;
    }
    let rest = line[4..].trim_start().strip_prefix('=')?;
    Some(rest.trim())
}

/// `[KEY] value` as `(KEY upper case, value trimmed)`.
fn keyword(line: &str) -> Option<(String, String)> {
    let rest = line.strip_prefix('[')?;
    let end = rest.find(']')?;
    let key = rest[..end].trim();
    if key.is_empty() {
        return None;
    }
    Some((key.to_ascii_uppercase(), rest[end + 1..].trim().to_string()))
}

/// The line without a leading byte-order mark (UTF-8, or UTF-8 read as Latin-1).
fn strip_bom(line: &str) -> &str {
    line.trim_start_matches('\u{feff}')
        .trim_start_matches("\u{ef}\u{bb}\u{bf}")
}

/// `MANUFAC LUMCAT: LUMINAIRE` of those given, else the first label; white space collapsed,
/// control characters dropped, at most [`DESCRIPTION_CHARS`] characters.
fn description(keywords: &[(String, String)], labels: &[String]) -> String {
    let get = |key: &str| {
        keywords
            .iter()
            .find(|(k, v)| k == key && !v.is_empty())
            .map(|(_, v)| v.as_str())
    };
    let maker: Vec<&str> = [get("MANUFAC"), get("LUMCAT")]
        .into_iter()
        .flatten()
        .collect();
    let maker = maker.join(" ");
    let text = match (get("LUMINAIRE"), maker.is_empty()) {
        (Some(lum), false) => format!("{maker}: {lum}"),
        (Some(lum), true) => lum.to_string(),
        (None, false) => maker,
        (None, true) => labels.first().cloned().unwrap_or_default(),
    };
    let words: Vec<&str> = text.split_whitespace().collect();
    let clean: String = words
        .join(" ")
        .chars()
        .filter(|c| !c.is_control())
        .collect();
    if clean.chars().count() <= DESCRIPTION_CHARS {
        clean
    } else {
        let mut short: String = clean.chars().take(DESCRIPTION_CHARS - 3).collect();
        short.push_str("...");
        short
    }
}

fn field_error(
    path: &Path,
    line: usize,
    field: &str,
    reason: impl Into<String>,
) -> PhotometryError {
    PhotometryError::Field {
        path: path.to_path_buf(),
        line,
        field: field.to_string(),
        reason: reason.into(),
    }
}

/// A number as the file spells it, with the line it is on (1-based).
#[derive(Clone, Copy)]
struct Token<'a> {
    text: &'a str,
    line: usize,
}

/// The numbers of a file in order, read one field at a time.
struct Cursor<'a> {
    path: &'a Path,
    tokens: Vec<Token<'a>>,
    next: usize,
    /// The line where the data ends (of the last number, or the line before the data): where
    /// a missing number is reported.
    end_line: usize,
}

impl<'a> Cursor<'a> {
    /// The numbers of `lines`, the first of which is line `first_line`; `before` is the line
    /// before them.
    fn new(path: &'a Path, lines: &[&'a str], first_line: usize, before: usize) -> Cursor<'a> {
        let tokens: Vec<Token<'a>> = lines
            .iter()
            .enumerate()
            .flat_map(|(i, line)| {
                line.split(|c: char| c.is_whitespace() || c == ',')
                    .filter(|t| !t.is_empty())
                    .map(move |text| Token {
                        text,
                        line: first_line + i,
                    })
            })
            .collect();
        let end_line = tokens.last().map_or(before, |t| t.line);
        Cursor {
            path,
            tokens,
            next: 0,
            end_line,
        }
    }

    fn error(&self, line: usize, field: &str, reason: impl Into<String>) -> PhotometryError {
        field_error(self.path, line, field, reason)
    }

    fn at_end(&self) -> bool {
        self.next >= self.tokens.len()
    }

    /// The next number (finite) and its line.
    fn number(&mut self, field: &str) -> Result<(f64, usize), PhotometryError> {
        let Some(&Token { text, line }) = self.tokens.get(self.next) else {
            return Err(self.error(self.end_line, field, "the file ends before this value"));
        };
        self.next += 1;
        let shown = || {
            let t: String = text.chars().take(24).collect();
            format!("{t:?}")
        };
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok((v, line)),
            Ok(_) => Err(self.error(line, field, format!("{} is not a finite number", shown()))),
            Err(_) => Err(self.error(line, field, format!("{} is not a number", shown()))),
        }
    }

    /// The next number, which must be a whole number in `range`.
    fn whole(
        &mut self,
        field: &str,
        range: RangeInclusive<i64>,
    ) -> Result<(i64, usize), PhotometryError> {
        let (v, line) = self.number(field)?;
        if v.fract() != 0.0 {
            return Err(self.error(line, field, format!("{v} is not a whole number")));
        }
        if v < *range.start() as f64 || v > *range.end() as f64 {
            return Err(self.error(
                line,
                field,
                format!("{v} is outside {}..={}", range.start(), range.end()),
            ));
        }
        Ok((v as i64, line))
    }

    /// The next number, which must be > 0.
    fn positive(&mut self, field: &str) -> Result<(f64, usize), PhotometryError> {
        let (v, line) = self.number(field)?;
        if v > 0.0 {
            Ok((v, line))
        } else {
            Err(self.error(line, field, format!("{v} must be > 0")))
        }
    }

    /// `n` numbers, strictly ascending and within `range`; the line of the first.
    fn ascending(
        &mut self,
        field: &str,
        n: usize,
        range: (f64, f64),
    ) -> Result<(Vec<f64>, usize), PhotometryError> {
        let mut values = Vec::new();
        let mut first_line = self.end_line;
        for k in 0..n {
            if self.at_end() {
                return Err(self.error(
                    self.end_line,
                    field,
                    format!("the file ends after {k} of the {n} values"),
                ));
            }
            let (v, line) = self.number(field)?;
            if k == 0 {
                first_line = line;
            }
            if !(range.0..=range.1).contains(&v) {
                return Err(self.error(
                    line,
                    field,
                    format!("{v} is outside [{}, {}]", range.0, range.1),
                ));
            }
            if let Some(&prev) = values.last() {
                if v <= prev {
                    return Err(self.error(
                        line,
                        field,
                        format!("{v} after {prev}: the angles must be strictly ascending"),
                    ));
                }
            }
            values.push(v);
        }
        Ok((values, first_line))
    }
}

/// The tilt table: geometry, number of pairs, angles, factors.
fn read_tilt(numbers: &mut Cursor) -> Result<TiltTable, PhotometryError> {
    let (geometry, _) = numbers.whole("lamp-to-luminaire geometry", 1..=3)?;
    let (pairs, _) = numbers.whole("number of tilt angles", 1..=MAX_TILT_PAIRS as i64)?;
    let pairs = pairs as usize;
    let (angles, _) = numbers.ascending("tilt angle", pairs, (f64::MIN, f64::MAX))?;
    let mut factors = Vec::new();
    for k in 0..pairs {
        if numbers.at_end() {
            return Err(numbers.error(
                numbers.end_line,
                "tilt multiplying factor",
                format!("the file ends after {k} of the {pairs} values"),
            ));
        }
        let (f, line) = numbers.number("tilt multiplying factor")?;
        if f < 0.0 {
            return Err(numbers.error(line, "tilt multiplying factor", format!("{f} is negative")));
        }
        factors.push(f);
    }
    Ok(TiltTable {
        geometry: geometry as u32,
        angles,
        factors,
    })
}

/// The tilt table of `TILT=<name>`, a file beside the `.ies` file (read as Latin-1).
fn read_tilt_file(ies: &Path, name: &str) -> Result<TiltTable, PhotometryError> {
    let file: PathBuf = ies.parent().unwrap_or(Path::new("")).join(name);
    let io = |error| PhotometryError::Io {
        path: file.clone(),
        error,
    };
    let mut bytes = Vec::new();
    std::fs::File::open(&file)
        .and_then(|f| f.take(MAX_TILT_FILE_BYTES).read_to_end(&mut bytes))
        .map_err(io)?;
    let text: String = bytes.iter().map(|&b| b as char).collect();
    let lines = super::split_lines(&text);
    let mut numbers = Cursor::new(&file, &lines, 1, 1);
    read_tilt(&mut numbers)
}

/// The two lines of numbers before the angles.
struct Block {
    lamps: i64,
    /// None for absolute photometry.
    lumens_per_lamp: Option<f64>,
    n_vertical: usize,
    n_horizontal: usize,
    kind: PhotometricType,
    metres_per_unit: f64,
    /// Width, length, height as the file gives them (signed, file units).
    opening: [f64; 3],
    /// Candela multiplier × ballast factor × ballast-lamp photometric factor.
    factor: f64,
}

fn read_block(numbers: &mut Cursor, revision: Revision) -> Result<Block, PhotometryError> {
    let (lamps, _) = numbers.whole("number of lamps", 1..=MAX_LAMPS)?;
    let (lumens, line) = numbers.number("lumens per lamp")?;
    let lumens_per_lamp = if lumens == -1.0 {
        None
    } else if lumens > 0.0 {
        Some(lumens)
    } else {
        return Err(numbers.error(
            line,
            "lumens per lamp",
            format!("{lumens} must be > 0, or -1 for absolute photometry"),
        ));
    };
    let (multiplier, _) = numbers.positive("candela multiplier")?;
    let max = MAX_ANGLES as i64;
    let (n_vertical, _) = numbers.whole("number of vertical angles", 2..=max)?;
    let (n_horizontal, _) = numbers.whole("number of horizontal angles", 1..=max)?;
    let (kind, _) = numbers.whole("photometric type", 1..=3)?;
    let kind = match kind {
        1 => PhotometricType::C,
        2 => PhotometricType::B,
        _ => PhotometricType::A,
    };
    let (units, _) = numbers.whole("units type", 1..=2)?;
    let metres_per_unit = if units == 1 { METRES_PER_FOOT } else { 1.0 };
    let (width, _) = numbers.number("luminous opening width")?;
    let (length, _) = numbers.number("luminous opening length")?;
    let (height, _) = numbers.number("luminous opening height")?;
    let (ballast, _) = numbers.positive("ballast factor")?;
    let lamp_factor = match revision {
        Revision::Lm2019 => numbers.number(revision.lamp_factor_field()).map(|_| 1.0)?,
        _ => numbers.positive(revision.lamp_factor_field())?.0,
    };
    let (watts, line) = numbers.number("input watts")?;
    if watts < 0.0 {
        return Err(numbers.error(line, "input watts", format!("{watts} is negative")));
    }
    Ok(Block {
        lamps,
        lumens_per_lamp,
        n_vertical: n_vertical as usize,
        n_horizontal: n_horizontal as usize,
        kind,
        metres_per_unit,
        opening: [width, length, height],
        factor: multiplier * ballast * lamp_factor,
    })
}

/// The angles and the absolute candela table, with the lines where each section starts.
struct Table {
    vertical: Vec<f64>,
    horizontal: Vec<f64>,
    /// `candela[h][v]`, cd (multipliers applied).
    candela: Vec<Vec<f64>>,
    vertical_line: usize,
    horizontal_line: usize,
    candela_line: usize,
}

fn read_table(numbers: &mut Cursor, block: &Block) -> Result<Table, PhotometryError> {
    let (v_range, h_range) = match block.kind {
        PhotometricType::C => ((0.0, 180.0), (0.0, 360.0)),
        PhotometricType::A | PhotometricType::B => ((-90.0, 90.0), (-180.0, 180.0)),
    };
    let (vertical, vertical_line) =
        numbers.ascending("vertical angle", block.n_vertical, v_range)?;
    let (horizontal, horizontal_line) =
        numbers.ascending("horizontal angle", block.n_horizontal, h_range)?;
    let field = "candela value";
    let total = vertical.len() * horizontal.len();
    let mut candela = Vec::new();
    let mut candela_line = numbers.end_line;
    for &h in &horizontal {
        let mut row = Vec::with_capacity(vertical.len());
        for &v in &vertical {
            if numbers.at_end() {
                let read = candela.len() * vertical.len() + row.len();
                return Err(numbers.error(
                    numbers.end_line,
                    field,
                    format!(
                        "the file ends after {read} of the {total} values ({} horizontal x {} \
                         vertical angles)",
                        horizontal.len(),
                        vertical.len()
                    ),
                ));
            }
            let (value, line) = numbers.number(field)?;
            if candela.is_empty() && row.is_empty() {
                candela_line = line;
            }
            if value < 0.0 {
                return Err(numbers.error(
                    line,
                    field,
                    format!("{value} (horizontal {h}, vertical {v}) is negative"),
                ));
            }
            let absolute = value * block.factor;
            if !absolute.is_finite() {
                return Err(numbers.error(
                    line,
                    field,
                    format!("{value} times the multipliers {} overflows", block.factor),
                ));
            }
            row.push(absolute);
        }
        candela.push(row);
    }
    Ok(Table {
        vertical,
        horizontal,
        candela,
        vertical_line,
        horizontal_line,
        candela_line,
    })
}

/// A [`TableError`] as a field error at the line where its section starts.
fn table_error(path: &Path, error: TableError, table: &Table) -> PhotometryError {
    let vertical = (table.vertical_line, "vertical angle");
    let horizontal = (table.horizontal_line, "horizontal angle");
    let (line, field) = match &error {
        TableError::NotAscending { which, .. }
        | TableError::AngleRange { which, .. }
        | TableError::AngleStep { which, .. }
        | TableError::Empty { which } => {
            if *which == "vertical" {
                vertical
            } else {
                horizontal
            }
        }
        TableError::Symmetry { .. } => horizontal,
        TableError::Shape { .. } | TableError::Candela { .. } => {
            (table.candela_line, "candela value")
        }
    };
    field_error(path, line, field, error.to_string())
}

/// The luminous opening of signed sizes `width` (C90), `length` (C0), `height` (file units,
/// `metres_per_unit` m each), after LM-63-19 Table 1 (`-` a negative size, `0` zero, `+`
/// positive; the shape's sizes are the absolute values in metres):
///
/// | width | length | height | LM-63-19 | [`OpeningShape`] |
/// |---|---|---|---|---|
/// | 0 | 0 | 0 | point | `Point` |
/// | + | + | 0 / + | rectangle (with luminous sides) | `Rectangle` |
/// | - | - | 0 | circle (equal) / ellipse | `Ellipse` |
/// | - | - | + | vertical cylinder, circular / elliptical | `Ellipse` with height |
/// | - | - | - | sphere (equal) / ellipsoidal spheroid | `Sphere` |
/// | - | + | - | horizontal cylinder along photometric horizontal (C0) | `CylinderAlongLength` |
/// | + | - | - | horizontal cylinder perpendicular to it (along C90) | `CylinderAlongWidth` |
/// | - | 0 | - | vertical circle / ellipse facing photometric horizontal | see below |
///
/// The vertical disc is a `CylinderAlongLength` of length 0 (a disc in the `y`-`z` plane).
///
/// The nearest shape for what the table leaves undefined: `0 - -` the disc facing C90
/// (`CylinderAlongWidth` of width 0); `0 + -` and `+ 0 -` cylinders along length or width
/// of diameter |height| (LM-63-95); `0 0 -` a sphere of diameter |height|; `+ + -` a
/// rectangle of height |height|; one of width, length negative and height >= 0 an ellipse
/// (LM-63-95's circle `-d 0 0`, vertical cylinder `-d 0 h` and ellipses `-w l h`); any other
/// sizes >= 0 a rectangle (possibly degenerate: a line, or luminous sides only).
fn opening(width: f64, length: f64, height: f64, metres_per_unit: f64) -> LuminousOpening {
    use std::cmp::Ordering::{Equal as Z, Greater as P, Less as N};
    use OpeningShape::*;
    let sign = |x: f64| x.partial_cmp(&0.0).unwrap_or(Z);
    let (w, l, h) = (
        width.abs() * metres_per_unit,
        length.abs() * metres_per_unit,
        height.abs() * metres_per_unit,
    );
    // (shape, length, width, height)
    let (shape, length, width, height) = match (sign(width), sign(length), sign(height)) {
        (Z, Z, Z) => (Point, 0.0, 0.0, 0.0),
        (N, N, N) => (Sphere, l, w, h),
        (N, N, _) => (Ellipse, l, w, h),
        (N, _, N) => (CylinderAlongLength, l, w, h),
        (_, N, N) => (CylinderAlongWidth, l, w, h),
        (Z, P, N) => (CylinderAlongLength, l, h, h),
        (P, Z, N) => (CylinderAlongWidth, h, w, h),
        (Z, Z, N) => (Sphere, h, h, h),
        (P, P, N) => (Rectangle, l, w, h),
        (N, Z, _) => (Ellipse, w, w, h),
        (Z, N, _) => (Ellipse, l, l, h),
        (N, P, _) | (P, N, _) => (Ellipse, l, w, h),
        _ => (Rectangle, l, w, h),
    };
    LuminousOpening {
        shape,
        length,
        width,
        height,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const COSINE: &str = include_str!("../../data/luminaires/cosine_c_rotational.ies");
    const DOWNLIGHT: &str = include_str!("../../data/luminaires/downlight_quadrant.ies");
    const WALLWASH: &str = include_str!("../../data/luminaires/wallwash_bilateral.ies");
    const ASYM: &str = include_str!("../../data/luminaires/asym_full.ies");
    const SIDE: &str = include_str!("../../data/luminaires/side90_270.ies");
    const FLOOD: &str = include_str!("../../data/luminaires/floodlight_type_b.ies");
    const TYPE_A: &str = include_str!("../../data/luminaires/type_a_full.ies");
    const TILT: &str = include_str!("../../data/luminaires/tilt_include.ies");
    const CIRCULAR: &str = include_str!("../../data/luminaires/circular_opening.ies");

    const SAMPLES: [(&str, &str); 9] = [
        ("cosine_c_rotational", COSINE),
        ("downlight_quadrant", DOWNLIGHT),
        ("wallwash_bilateral", WALLWASH),
        ("asym_full", ASYM),
        ("side90_270", SIDE),
        ("floodlight_type_b", FLOOD),
        ("type_a_full", TYPE_A),
        ("tilt_include", TILT),
        ("circular_opening", CIRCULAR),
    ];

    fn read(text: &str) -> Result<Photometry, PhotometryError> {
        parse(text, Path::new("test.ies"))
    }

    fn sample(text: &str) -> Photometry {
        read(text).unwrap_or_else(|e| panic!("{e}"))
    }

    fn cosd(a: f64) -> f64 {
        a.to_radians().cos()
    }

    fn sind(a: f64) -> f64 {
        a.to_radians().sin()
    }

    fn steps(first: f64, last: f64, step: f64) -> Vec<f64> {
        let n = ((last - first) / step).round() as usize;
        (0..=n).map(|k| first + k as f64 * step).collect()
    }

    /// `I` at the file's angles (degrees): `(phi, theta) = (C, gamma)` for type C and
    /// `(H, 90 - V)` for types A and B.
    fn at(p: &Photometry, h: f64, v: f64) -> f64 {
        p.intensity_at(h.to_radians(), p.kind.theta_of_vertical(v).to_radians())
    }

    /// Asserts `I` at every (h, v) of the grid is `truth(h, v)` to `tol`.
    fn assert_grid(
        p: &Photometry,
        hs: &[f64],
        vs: &[f64],
        tol: f64,
        truth: impl Fn(f64, f64) -> f64,
    ) {
        for &h in hs {
            for &v in vs {
                let (got, want) = (at(p, h, v), truth(h, v));
                assert!((got - want).abs() <= tol, "h {h} v {v}: {got} vs {want}");
            }
        }
    }

    /// Angle lists equal to 1e-9 degrees (the table keeps radians).
    fn assert_angles(got: &[f64], want: &[f64]) {
        assert_eq!(got.len(), want.len(), "{got:?} vs {want:?}");
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-9, "{got:?} vs {want:?}");
        }
    }

    fn assert_close(got: f64, want: f64, tol: f64) {
        assert!((got - want).abs() <= tol, "{got} vs {want}");
    }

    #[test]
    fn cosine_file_is_exact_at_table_points_and_its_flux_is_pi_kilo_lumens() {
        let p = sample(COSINE);
        assert_eq!(p.kind, PhotometricType::C);
        assert_eq!(p.symmetry, Symmetry::Rotational);
        let (phi, theta) = p.angles_deg();
        assert_angles(&phi, &[0.0, 360.0]);
        assert_eq!(theta.len(), 19);
        let gammas = steps(0.0, 90.0, 5.0);
        // Every azimuth is the same column: 1000 cos(gamma) to the file's 1e-10 cd.
        assert_grid(&p, &[0.0, 37.0, 200.0, 359.0], &gammas, 1e-9, |_, g| {
            if g < 90.0 {
                1000.0 * cosd(g)
            } else {
                0.0
            }
        });
        // Flux of the interpolant, by composite Simpson (2000 panels per 5-degree cell) of
        // 2 pi int I_lin(t) sin(t) dt: the same to 1e-12.
        let lin = |t: f64| {
            let g = t.to_degrees();
            let j = ((g / 5.0).floor() as usize).min(17);
            let (g0, g1) = (5.0 * j as f64, 5.0 * (j + 1) as f64);
            let i1 = if j + 1 == 18 { 0.0 } else { 1000.0 * cosd(g1) };
            let i0 = 1000.0 * cosd(g0);
            i0 + (i1 - i0) * (g - g0) / (g1 - g0)
        };
        let mut flux = 0.0;
        for j in 0..18 {
            let (a, b) = (
                (5.0 * j as f64).to_radians(),
                (5.0 * (j + 1) as f64).to_radians(),
            );
            let n = 2000;
            let hstep = (b - a) / n as f64;
            let f = |t: f64| lin(t.clamp(a, b)) * t.sin();
            let mut s = f(a) + f(b);
            for k in 1..n {
                s += f(a + k as f64 * hstep) * if k % 2 == 1 { 4.0 } else { 2.0 };
            }
            flux += 2.0 * PI * s * hstep / 3.0;
        }
        assert!(
            (p.flux() / flux - 1.0).abs() < 1e-12,
            "{} vs {flux}",
            p.flux()
        );
        // Against the cosine lobe's pi * 1000 lm: the chords lie below the concave cosine, by
        // about step^2 / 12 = 6.3e-4 relative at 5 degrees.
        let rel = p.flux() / (PI * 1000.0) - 1.0;
        assert!(rel < 0.0 && rel > -1e-3, "{rel}");
        assert_eq!(p.declared.lamp_lumens, None);
        assert_eq!(p.declared.luminaire_lumens, None);
        assert_eq!(p.opening, LuminousOpening::POINT);
        assert_eq!(p.tilt, None);
        assert_eq!(
            p.description,
            "Radiosity Samples COS-1000: Ideal cosine emitter, 1000 cd at nadir (Lambertian \
             disc seen from below)"
        );
    }

    #[test]
    fn downlight_quadrant_expands_and_converts_feet() {
        let p = sample(DOWNLIGHT);
        assert_eq!(
            (p.kind, p.symmetry),
            (PhotometricType::C, Symmetry::Quadrant)
        );
        let (phi, theta) = p.angles_deg();
        assert_angles(&phi, &steps(0.0, 360.0, 22.5));
        assert_angles(&theta, &steps(0.0, 90.0, 5.0));
        let truth = |c: f64, g: f64| {
            if g < 90.0 {
                720.0 * cosd(g).powf(2.5) * (1.0 + 0.06 * cosd(2.0 * c) * sind(g))
            } else {
                0.0
            }
        };
        // Tabulated to 0.1 cd; the mirrored quadrants carry the same values.
        let all_c: Vec<f64> = steps(0.0, 337.5, 22.5);
        assert_grid(&p, &all_c, &steps(0.0, 90.0, 5.0), 0.05 + 1e-9, truth);
        assert_eq!(p.declared.lamp_lumens, Some(1800.0));
        assert_eq!(p.opening.shape, OpeningShape::Rectangle);
        assert_close(p.opening.length, 0.3048, 1e-15);
        assert_close(p.opening.width, 0.1524, 1e-15);
        assert_eq!(p.opening.height, 0.0);
        // 2 pi 720 / 3.5 lm (the cos 2C term integrates to zero), within the interpolation.
        let lobe = 2.0 * PI * 720.0 / 3.5;
        assert!(
            (p.flux() / lobe - 1.0).abs() < 5e-3,
            "{} vs {lobe}",
            p.flux()
        );
    }

    #[test]
    fn wallwash_applies_the_multiplier_and_the_ballast_factor() {
        let p = sample(WALLWASH);
        assert_eq!(p.symmetry, Symmetry::AboutC0C180);
        let (phi, theta) = p.angles_deg();
        assert_angles(&phi, &steps(0.0, 360.0, 22.5));
        assert_angles(&theta, &steps(0.0, 90.0, 10.0));
        // File values x 2.0 (multiplier) x 0.9 (ballast factor) x 1.0.
        let k = 2.0 * 0.9;
        let truth = |c: f64, g: f64| {
            k * (90.0 * cosd(g).max(0.0).powf(1.5)
                + 130.0 * cosd(c).max(0.0).powf(1.5) * sind(g).powi(2) * cosd(g).max(0.0).sqrt())
        };
        assert_grid(
            &p,
            &steps(0.0, 337.5, 22.5),
            &steps(0.0, 90.0, 10.0),
            k * 0.05 + 1e-9,
            truth,
        );
        assert_close(at(&p, 0.0, 0.0), 162.0, 1e-12);
        assert_eq!(p.declared.lamp_lumens, Some(3000.0));
        assert_eq!(p.opening.shape, OpeningShape::Rectangle);
        assert_eq!((p.opening.width, p.opening.length), (0.1, 1.2));
        assert_eq!(
            p.description,
            "Radiosity Samples WW-1200: Linear wall washer, kick toward C0"
        );
    }

    #[test]
    fn asym_2019_file_has_no_symmetry_and_ignores_the_file_generation_type() {
        let p = sample(ASYM);
        assert_eq!(p.symmetry, Symmetry::None);
        let (phi, theta) = p.angles_deg();
        assert_angles(&phi, &steps(0.0, 360.0, 30.0));
        assert_angles(&theta, &steps(0.0, 180.0, 15.0));
        let truth = |c: f64, g: f64| {
            if g <= 90.0 {
                400.0 * cosd(g).powi(2) * (1.0 + 0.4 * cosd(c - 60.0) * sind(g))
            } else {
                -60.0 * cosd(g) * (1.0 + 0.2 * sind(c) * sind(g))
            }
        };
        // The ballast line's 1.10000 (accredited lab) multiplies nothing.
        assert_grid(
            &p,
            &steps(0.0, 330.0, 30.0),
            &steps(0.0, 180.0, 15.0),
            0.05 + 1e-9,
            truth,
        );
        assert_eq!(at(&p, 0.0, 0.0), 400.0);
        assert_eq!(at(&p, 90.0, 180.0), 60.0);
        assert_eq!(p.declared.lamp_lumens, None);
        assert_eq!(
            p.opening,
            LuminousOpening {
                shape: OpeningShape::Rectangle,
                length: 0.6,
                width: 0.3,
                height: 0.05
            }
        );
        assert_eq!(
            p.description,
            "Radiosity Samples AS-360: Asymmetric pendant, direct/indirect"
        );
    }

    #[test]
    fn side_emitter_in_the_1986_layout_mirrors_about_c90_c270() {
        let p = sample(SIDE);
        assert_eq!(p.symmetry, Symmetry::AboutC90C270);
        let (phi, _) = p.angles_deg();
        assert_angles(&phi, &steps(0.0, 360.0, 30.0));
        let truth = |c: f64, g: f64| {
            if g < 90.0 {
                300.0 * cosd(g) * (1.0 + 0.5 * sind(c) * sind(g))
            } else {
                0.0
            }
        };
        // C0..C90 and C270..C360 come from C180..C90 and C270..C180 by I(C) = I(180 - C).
        assert_grid(
            &p,
            &steps(0.0, 330.0, 30.0),
            &steps(0.0, 90.0, 10.0),
            0.05 + 1e-9,
            truth,
        );
        assert_eq!(at(&p, 30.0, 40.0), at(&p, 150.0, 40.0));
        assert_eq!(p.declared.lamp_lumens, Some(1200.0));
        assert_eq!(
            p.description,
            "RADIOSITY SAMPLES SIDE-EMITTING WALL LIGHT SE-90"
        );
        assert_eq!((p.opening.width, p.opening.length), (0.2, 0.1));
    }

    #[test]
    fn type_b_floodlight_is_laterally_symmetric() {
        let p = sample(FLOOD);
        assert_eq!(
            (p.kind, p.symmetry),
            (PhotometricType::B, Symmetry::Lateral)
        );
        let (phi, theta) = p.angles_deg();
        assert_angles(&phi, &steps(-90.0, 90.0, 10.0));
        assert_angles(&theta, &steps(0.0, 180.0, 10.0));
        let truth = |h: f64, v: f64| {
            45000.0 * (-(h / 18.0).powi(2) - ((v - 5.0) / 11.0).powi(2)).exp()
                + 150.0 * cosd(h).max(0.0) * cosd(v).max(0.0)
        };
        assert_grid(
            &p,
            &steps(-90.0, 90.0, 10.0),
            &steps(-90.0, 90.0, 10.0),
            0.05 + 1e-9,
            |h, v| truth(h.abs(), v),
        );
        assert_eq!(p.declared.lamp_lumens, Some(20000.0));
        assert_eq!(p.opening.shape, OpeningShape::Rectangle);
    }

    #[test]
    fn type_a_file_covers_minus_90_to_90_without_symmetry() {
        let p = sample(TYPE_A);
        assert_eq!((p.kind, p.symmetry), (PhotometricType::A, Symmetry::None));
        let (phi, theta) = p.angles_deg();
        assert_angles(&phi, &steps(-90.0, 90.0, 15.0));
        assert_angles(&theta, &steps(0.0, 180.0, 15.0));
        let truth = |h: f64, v: f64| {
            800.0 * (-((h - 10.0) / 25.0).powi(2) - (v / 15.0).powi(2)).exp() + 5.0
        };
        assert_grid(
            &p,
            &steps(-90.0, 90.0, 15.0),
            &steps(-90.0, 90.0, 15.0),
            0.05 + 1e-9,
            truth,
        );
        assert!(at(&p, 15.0, 0.0) > at(&p, -15.0, 0.0) + 100.0);
        // Behind the tabulated azimuths: dark.
        assert_eq!(at(&p, 120.0, 0.0), 0.0);
        assert_eq!(p.opening, LuminousOpening::POINT);
    }

    #[test]
    fn tilt_include_table_spans_lines() {
        let p = sample(TILT);
        let tilt = p.tilt.as_ref().expect("a tilt table");
        assert_eq!(tilt.geometry, 1);
        assert_eq!(tilt.angles, steps(0.0, 90.0, 15.0));
        assert_eq!(tilt.factors, vec![1.0, 0.98, 0.95, 0.90, 0.84, 0.77, 0.70]);
        assert_close(tilt.factor(37.5), 0.925, 1e-12);
        // The tilt is kept, not applied: nadir is the file's 5000 cd.
        assert_eq!(at(&p, 0.0, 0.0), 5000.0);
        assert_eq!(p.declared.lamp_lumens, Some(32000.0));
        // -0.25 -0.25 0.3: a vertical circular cylinder.
        assert_eq!(
            p.opening,
            LuminousOpening {
                shape: OpeningShape::Ellipse,
                length: 0.25,
                width: 0.25,
                height: 0.3
            }
        );
    }

    #[test]
    fn circular_opening_and_up_light() {
        let p = sample(CIRCULAR);
        assert_eq!(
            p.opening,
            LuminousOpening {
                shape: OpeningShape::Ellipse,
                length: 0.15,
                width: 0.15,
                height: 0.0
            }
        );
        let (_, theta) = p.angles_deg();
        assert_angles(&theta, &steps(0.0, 180.0, 10.0));
        assert_eq!(at(&p, 0.0, 180.0), 60.0);
        // Two cosine lobes, pi (250 + 60) lm, less ~ step^2 / 12 = 2.5e-3 at 10 degrees.
        let rel = p.flux() / (PI * 310.0) - 1.0;
        assert!(rel < 0.0 && rel > -4e-3, "{rel}");
        assert_eq!(p.declared.lamp_lumens, Some(1500.0));
    }

    #[test]
    fn tilt_file_is_read_beside_the_ies_file() {
        let dir = tempfile::tempdir().unwrap();
        let body = "1 -1 1 3 1 1 2 0 0 0\n1 1 10\n0 45 90\n0\n100 70 0\n";
        let ies = dir.path().join("lamp.ies");
        std::fs::write(
            dir.path().join("lamp_tilt.dat"),
            "2\r\n3\r\n0 45\r\n90\r\n1.0, 0.9, 0.8\r\n",
        )
        .unwrap();
        let text = format!("IESNA:LM-63-2002\n[TEST] T\nTILT=lamp_tilt.dat\n{body}");
        std::fs::write(&ies, &text).unwrap();
        let p = super::super::load(&ies).unwrap();
        let tilt = p.tilt.expect("tilt table");
        assert_eq!(tilt.geometry, 2);
        assert_eq!(tilt.angles, vec![0.0, 45.0, 90.0]);
        assert_eq!(tilt.factors, vec![1.0, 0.9, 0.8]);
        // A missing tilt file: an I/O error naming it.
        let text = format!("IESNA:LM-63-2002\nTILT=nowhere.tlt\n{body}");
        match parse(&text, &ies) {
            Err(PhotometryError::Io { path, .. }) => {
                assert_eq!(path, dir.path().join("nowhere.tlt"))
            }
            other => panic!("{other:?}"),
        }
        // A malformed tilt file: the error names the tilt file and its line.
        std::fs::write(dir.path().join("bad.tlt"), "1\n\n0\n").unwrap();
        let text = format!("IESNA:LM-63-2002\nTILT=bad.tlt\n{body}");
        match parse(&text, &ies) {
            Err(PhotometryError::Field {
                path, line, field, ..
            }) => {
                assert_eq!(path, dir.path().join("bad.tlt"));
                assert_eq!((line, field.as_str()), (3, "number of tilt angles"));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn line_endings_commas_and_wrapping_do_not_matter() {
        let p = sample(COSINE);
        assert_eq!(sample(&COSINE.replace('\n', "\r\n")), p);
        assert_eq!(sample(&COSINE.replace('\n', "\r")), p);
        // The numbers one per line, or comma-separated on one line.
        let (head, numbers) = COSINE.split_at(COSINE.find("TILT=NONE\n").unwrap() + 10);
        let tokens: Vec<&str> = numbers.split_whitespace().collect();
        assert_eq!(sample(&format!("{head}{}\n", tokens.join("\n"))), p);
        assert_eq!(sample(&format!("{head}{}", tokens.join(","))), p);
        assert_eq!(sample(&format!("{head}{}", tokens.join(" ,\t"))), p);
        // Trailing numbers after the table are ignored.
        assert_eq!(sample(&format!("{COSINE}0 0 0\n")), p);
    }

    /// A one-lamp quadrant file of revision line `first` and ballast line `ballast`.
    fn small(first: &str, ballast: &str) -> String {
        format!(
            "{first}\n[TEST] S\nTILT=NONE\n1 1000 1.0 3 2 1 2 0 0 0\n{ballast}\n\
             0 45 90\n0 90\n100 80 50\n100 70 40\n"
        )
    }

    #[test]
    fn ballast_lamp_factor_applies_before_2019_only() {
        for first in [
            "IESNA:LM-63-2002",
            "IESNA:LM-63-1995",
            "IESNA91",
            "[TEST] 86",
        ] {
            let p = sample(&small(first, "0.8 0.5 10"));
            assert_close(at(&p, 0.0, 0.0), 100.0 * 0.8 * 0.5, 1e-12);
            assert_close(at(&p, 90.0, 45.0), 70.0 * 0.4, 1e-12);
        }
        let p = sample(&small("IES:LM-63-2019", "0.8 1.00010 10"));
        assert_close(at(&p, 0.0, 0.0), 100.0 * 0.8, 1e-12);
        // LM-63-2019 without [ISSUEDATE] (or any keyword) is read.
        let p = sample(&small("IES:LM-63-2019", "1 1 10").replace("[TEST] S\n", ""));
        assert_eq!(at(&p, 0.0, 45.0), 80.0);
    }

    #[test]
    fn opening_shapes_follow_lm63_table_1() {
        use OpeningShape::*;
        type Sizes = (f64, f64, f64);
        // (width, length, height) in the file -> shape, (length, width, height) in metres.
        let cases: [(Sizes, OpeningShape, Sizes); 13] = [
            ((0.0, 0.0, 0.0), Point, (0.0, 0.0, 0.0)),
            ((0.5, 1.0, 0.0), Rectangle, (1.0, 0.5, 0.0)),
            ((0.5, 1.0, 0.2), Rectangle, (1.0, 0.5, 0.2)),
            ((-0.3, -0.3, 0.0), Ellipse, (0.3, 0.3, 0.0)),
            ((-0.3, -0.5, 0.0), Ellipse, (0.5, 0.3, 0.0)),
            ((-0.3, -0.3, 0.4), Ellipse, (0.3, 0.3, 0.4)),
            ((-0.3, -0.3, -0.3), Sphere, (0.3, 0.3, 0.3)),
            ((-0.2, 1.0, -0.2), CylinderAlongLength, (1.0, 0.2, 0.2)),
            ((1.0, -0.2, -0.2), CylinderAlongWidth, (0.2, 1.0, 0.2)),
            ((-0.2, 0.0, -0.3), CylinderAlongLength, (0.0, 0.2, 0.3)),
            // LM-63-95 circle and horizontal cylinder (undefined in LM-63-19).
            ((-0.2, 0.0, 0.0), Ellipse, (0.2, 0.2, 0.0)),
            ((0.0, 1.0, -0.2), CylinderAlongLength, (1.0, 0.2, 0.2)),
            ((0.5, 0.0, 0.0), Rectangle, (0.0, 0.5, 0.0)),
        ];
        for ((w, l, h), shape, (el, ew, eh)) in cases {
            let o = opening(w, l, h, 1.0);
            assert_eq!(o.shape, shape, "{w} {l} {h}");
            assert_eq!((o.length, o.width, o.height), (el, ew, eh), "{w} {l} {h}");
        }
        let o = opening(-1.0, -2.0, 0.0, METRES_PER_FOOT);
        assert_eq!((o.length, o.width), (0.6096, 0.3048));
    }

    /// The base of the malformed cases: it parses.
    const BASE: [&str; 10] = [
        "IESNA:LM-63-2002",
        "[TEST] BAD",
        "[MANUFAC] Radiosity Samples",
        "TILT=NONE",
        "1 -1 1.0 3 2 1 2 0 0 0",
        "1.0 1.0 10",
        "0 45 90",
        "0 90",
        "100 80 50",
        "100 70 40",
    ];

    /// BASE with line `n` (1-based) replaced by `text` (which may hold several lines).
    fn with_line(n: usize, text: &str) -> String {
        let mut lines: Vec<&str> = BASE.to_vec();
        lines[n - 1] = text;
        lines.join("\n") + "\n"
    }

    #[test]
    fn malformed_files_name_the_line_and_the_field() {
        let base = with_line(1, BASE[0]);
        let p = sample(&base);
        assert_eq!(p.symmetry, Symmetry::Quadrant);
        let tilt = |block: &str| with_line(4, &format!("TILT=INCLUDE\n{block}"));
        let cases: Vec<(String, usize, &str)> = vec![
            (
                with_line(5, "1 -1 1.0 3 2 4 2 0 0 0"),
                5,
                "photometric type",
            ),
            (with_line(5, "1 -1 1.0 3 2 1 3 0 0 0"), 5, "units type"),
            (
                with_line(5, "1 -1 1.0 0 2 1 2 0 0 0"),
                5,
                "number of vertical angles",
            ),
            (
                with_line(5, "1 -1 1.0 3 -2 1 2 0 0 0"),
                5,
                "number of horizontal angles",
            ),
            (
                with_line(5, "1 -1 1.0 100000 2 1 2 0 0 0"),
                5,
                "number of vertical angles",
            ),
            (
                with_line(5, "1 -1 1.0 3.5 2 1 2 0 0 0"),
                5,
                "number of vertical angles",
            ),
            (
                with_line(5, "1 -1 1.0 3 1e300 1 2 0 0 0"),
                5,
                "number of horizontal angles",
            ),
            (with_line(5, "0 -1 1.0 3 2 1 2 0 0 0"), 5, "number of lamps"),
            (with_line(5, "1 0 1.0 3 2 1 2 0 0 0"), 5, "lumens per lamp"),
            (
                with_line(5, "1 -1 inf 3 2 1 2 0 0 0"),
                5,
                "candela multiplier",
            ),
            (
                with_line(5, "1 -1 0 3 2 1 2 0 0 0"),
                5,
                "candela multiplier",
            ),
            (
                with_line(5, "1 -1 1.0 3 2 1 2 0 x 0"),
                5,
                "luminous opening length",
            ),
            (with_line(6, "-1.0 1.0 10"), 6, "ballast factor"),
            (
                with_line(6, "1.0 0 10"),
                6,
                "ballast-lamp photometric factor",
            ),
            (with_line(6, "1.0 1.0 abc"), 6, "input watts"),
            (with_line(6, "1.0 1.0 -5"), 6, "input watts"),
            (with_line(7, "0 90 45"), 7, "vertical angle"),
            (with_line(7, "0 45 200"), 7, "vertical angle"),
            (with_line(7, "0\n45 45"), 8, "vertical angle"),
            // Type C azimuths 10..100 fit no symmetry (from_table): the section's first line.
            (with_line(8, "10 100"), 8, "horizontal angle"),
            (with_line(8, "0 400"), 8, "horizontal angle"),
            (with_line(9, "100 NaN 50"), 9, "candela value"),
            (with_line(10, "100 70 -40"), 10, "candela value"),
            (with_line(10, "100 70"), 10, "candela value"),
            (with_line(10, "100 70 4x0"), 10, "candela value"),
            (
                with_line(9, "1e300 80 50").replace("1 -1 1.0", "1 -1 1e10"),
                9,
                "candela value",
            ),
            (with_line(4, "TILT="), 4, "TILT"),
            (with_line(4, "[OTHER] no tilt line"), 10, "TILT"),
            (BASE[..5].join("\n"), 5, "ballast factor"),
            (BASE[..4].join("\n"), 4, "number of lamps"),
            // TILT=INCLUDE without a table: "1 -1" reads as geometry 1, -1 pairs.
            (with_line(4, "TILT=INCLUDE"), 5, "number of tilt angles"),
            (tilt("5\n2\n0 90\n1 1"), 5, "lamp-to-luminaire geometry"),
            (tilt("1\n0\n0 90\n1 1"), 6, "number of tilt angles"),
            (tilt("1\n100000\n0 90\n1 1"), 6, "number of tilt angles"),
            (tilt("1\n2\n90 0\n1 1"), 7, "tilt angle"),
            (tilt("1\n2\n0 90\n1 -1"), 8, "tilt multiplying factor"),
            // Type B vertical angles run -90..90.
            (
                with_line(5, "1 -1 1.0 3 2 2 2 0 0 0").replace("0 45 90\n", "-90 0 100\n"),
                7,
                "vertical angle",
            ),
        ];
        for (text, line, field) in &cases {
            match read(text) {
                Err(PhotometryError::Field {
                    line: l, field: f, ..
                }) if l == *line && f == *field => {}
                other => panic!("expected line {line} {field}, got {other:?}\n{text}"),
            }
        }
        // The message names file, line, field and what is wrong.
        let e = read(&with_line(5, "1 -1 1.0 3 2 4 2 0 0 0")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "test.ies: line 5: photometric type: 4 is outside 1..=3"
        );
        let e = read(&with_line(10, "100 70")).unwrap_err();
        assert!(
            e.to_string().ends_with(
                "the file ends after 5 of the 6 values (2 horizontal x 3 vertical angles)"
            ),
            "{e}"
        );
        for empty in ["", "  \n\t\n", "\u{feff}\r\n"] {
            assert!(matches!(read(empty), Err(PhotometryError::Format { .. })));
        }
    }

    #[test]
    fn truncated_and_corrupted_files_never_panic() {
        let mut checked = 0;
        for (name, text) in SAMPLES {
            let last_token = text.trim_end().rfind(char::is_whitespace).unwrap() + 1;
            let bytes = text.as_bytes();
            // Every token boundary and every 7th byte.
            let cuts = (0..=text.len()).filter(|&i| {
                i % 7 == 0 || i == text.len() || (i > 0 && bytes[i - 1].is_ascii_whitespace())
            });
            for cut in cuts {
                let r = read(&text[..cut]);
                // Cut before the last candela value begins: some value is missing.
                if cut < last_token {
                    assert!(r.is_err(), "{name} cut at {cut} parsed");
                }
                checked += 1;
            }
            // One byte of junk at every 5th position.
            for (i, junk) in (0..text.len())
                .step_by(5)
                .zip([b'#', b'x', 0, b'-', 0xff].iter().cycle())
            {
                let mut b = bytes.to_vec();
                b[i] = *junk;
                let s: String = b.iter().map(|&c| c as char).collect();
                let _ = read(&s);
                checked += 1;
            }
        }
        // Binary junk, and junk after a TILT line.
        let junk: String = (0..=255u8).cycle().take(4096).map(|b| b as char).collect();
        assert!(read(&junk).is_err());
        assert!(read(&format!("TILT=NONE\n{junk}")).is_err());
        assert!(read(&format!("TILT=INCLUDE\n{junk}")).is_err());
        assert!(checked > 1000, "{checked}");
    }

    #[test]
    fn huge_counts_are_refused_before_the_table() {
        // 10000 x 10000 angles are allowed counts, but the file holds 11 numbers: it fails
        // where the data runs out, having allocated no more than it read.
        let e = read(&with_line(5, "1 -1 1.0 10000 10000 1 2 0 0 0")).unwrap_err();
        assert!(matches!(e, PhotometryError::Field { line: 8, .. }), "{e}");
        let text = with_line(5, "1 -1 1.0 3 10001 1 2 0 0 0");
        assert!(matches!(
            read(&text),
            Err(PhotometryError::Field { line: 5, .. })
        ));
        let text = with_line(4, "TILT=INCLUDE\n1\n1001\n0\n1");
        assert!(matches!(
            read(&text),
            Err(PhotometryError::Field { line: 6, .. })
        ));
    }
}
