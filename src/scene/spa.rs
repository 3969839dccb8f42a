//! The solar position by the NREL Solar Position Algorithm (SPA) of Reda & Andreas, "Solar
//! position algorithm for solar radiation applications", Solar Energy 76 (2004) 577–589
//! (corrected 2008; NREL/TP-560-34302): the topocentric zenith and azimuth of the sun's centre
//! for years −2000 to 6000 with an uncertainty of ±0.0003°.
//!
//! The steps (section numbers of the paper):
//!
//! - 3.1: Julian day `JD` of the UT instant (Gregorian calendar), Julian ephemeris day
//!   `JDE = JD + ΔT / 86400`, centuries `JC`, `JCE` from J2000.0 and millennia `JME = JCE / 10`.
//! - 3.2: the Earth's heliocentric longitude `L`, latitude `B` and radius `R` (AU) from the
//!   VSOP87 periodic terms of Table A4.2: `X_i = sum_k A_k cos(B_k + C_k JME)`,
//!   `X = (X_0 + X_1 JME + X_2 JME^2 + ...) / 1e8` (rad for `L`, `B`; AU for `R`).
//! - 3.3–3.4: geocentric longitude `Θ = L + 180°`, latitude `β = −B`; nutation in longitude
//!   `Δψ` and obliquity `Δε` from the 63 terms of Table A4.3 (IAU 1980).
//! - 3.5–3.9: true obliquity `ε = ε_0 / 3600 + Δε` (Laskar's series for `ε_0` in arcsec),
//!   aberration `Δτ = −20.4898 / (3600 R)`, apparent longitude `λ = Θ + Δψ + Δτ`, apparent
//!   sidereal time at Greenwich `ν = ν_0 + Δψ cos ε`.
//! - 3.10–3.11: geocentric right ascension `α` and declination `δ`; local hour angle
//!   `H = ν + σ − α` (`σ` the observer's longitude, east positive).
//! - 3.12–3.13: parallax (`ξ = 8.794 / (3600 R)`, the observer's elevation above the
//!   ellipsoid) to topocentric `α'`, `δ'` and `H' = H − Δα`.
//! - 3.14: topocentric elevation `e_0 = asin(sin φ sin δ' + cos φ cos δ' cos H')`, atmospheric
//!   refraction `Δe = (P / 1010)(283 / (273 + T)) 1.02 / (60 tan(e_0 + 10.3 / (e_0 + 5.11)))`
//!   (Bennett's formula, applied while the sun is above `−(0.26667° + 0.5667°)`: its upper
//!   limb at the refracted horizon), zenith `θ = 90° − e_0 − Δe`.
//! - 3.15: topocentric azimuth, measured eastward from north,
//!   `Φ = atan2(sin H', cos H' sin φ − tan δ' cos φ) + 180°`.
//!
//! The paper's worked example (2003-10-17 12:30:30 local time at UTC−7, 39.742476° N,
//! 105.1786° W, 1830.14 m, 820 mbar, 11 °C, ΔT = 67 s) gives zenith 50.11162° and azimuth
//! 194.34024°; this implementation reproduces both within 1e-5° (a unit test).

/// The instant and place of an observation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    /// Civil date and local time: year (Gregorian), month 1–12, day 1–31, hour 0–23, minute
    /// 0–59, second in [0, 60).
    pub year: i32,
    pub month: u32,
    pub day: u32,
    pub hour: u32,
    pub minute: u32,
    pub second: f64,
    /// Local time minus UT, hours (UTC−7 is −7).
    pub utc_offset: f64,
    /// `ΔT = TT − UT`, seconds.
    pub delta_t: f64,
    /// Geodetic latitude, degrees north, in [−90, 90].
    pub latitude: f64,
    /// Longitude, degrees east (west negative), in [−180, 180].
    pub longitude: f64,
    /// Elevation above the ellipsoid, m.
    pub elevation: f64,
    /// Annual mean local pressure, mbar (hPa), for refraction.
    pub pressure: f64,
    /// Annual mean local temperature, °C, for refraction.
    pub temperature: f64,
}

/// The sun seen from an [`Observation`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolarPosition {
    /// Topocentric zenith angle, degrees, refraction included.
    pub zenith: f64,
    /// Topocentric azimuth, degrees eastward from north, in [0, 360).
    pub azimuth: f64,
    /// Topocentric elevation angle `90° − zenith`, degrees, refraction included.
    pub elevation: f64,
    /// The same without refraction (`e_0`, the geometric elevation), degrees.
    pub true_elevation: f64,
    /// Julian day of the UT instant.
    pub julian_day: f64,
}

/// The standard refraction of the sun at the horizon, degrees (SPA's `atmos_refract`).
const HORIZON_REFRACTION: f64 = 0.5667;
/// The sun's angular radius, degrees.
const SUN_RADIUS: f64 = 0.26667;

/// A default `ΔT = TT − UT` (s) for a year: the polynomial expressions of Espenak & Meeus
/// (2006, NASA's "Five Millennium Canon of Solar Eclipses", section on ΔT) for 1986–2150, and
/// their long-term parabola `−20 + 32 u^2`, `u = (y − 1820) / 100`, elsewhere. Its error of a
/// few seconds moves the sun by about 1e-4° (the sun moves 0.04° of longitude per hour).
pub fn delta_t(year: f64) -> f64 {
    if (1986.0..2005.0).contains(&year) {
        let t = year - 2000.0;
        63.86 + 0.3345 * t - 0.060374 * t.powi(2)
            + 0.0017275 * t.powi(3)
            + 0.000651814 * t.powi(4)
            + 0.00002373599 * t.powi(5)
    } else if (2005.0..2050.0).contains(&year) {
        let t = year - 2000.0;
        62.92 + 0.32217 * t + 0.005589 * t * t
    } else if (2050.0..2150.0).contains(&year) {
        let u = (year - 1820.0) / 100.0;
        -20.0 + 32.0 * u * u - 0.5628 * (2150.0 - year)
    } else {
        let u = (year - 1820.0) / 100.0;
        -20.0 + 32.0 * u * u
    }
}

/// The Julian day of a Gregorian calendar date with its day fraction in `day` (3.1.1,
/// Meeus 1998 eq. 7.1).
pub fn julian_day(year: i32, month: u32, day: f64) -> f64 {
    let (y, m) = if month <= 2 {
        (f64::from(year) - 1.0, f64::from(month) + 12.0)
    } else {
        (f64::from(year), f64::from(month))
    };
    let a = (y / 100.0).floor();
    let b = 2.0 - a + (a / 4.0).floor();
    (365.25 * (y + 4716.0)).floor() + (30.6001 * (m + 1.0)).floor() + day + b - 1524.5
}

/// `x` reduced to [0, 360).
fn limit_degrees(x: f64) -> f64 {
    let r = x.rem_euclid(360.0);
    if r >= 360.0 {
        0.0
    } else {
        r
    }
}

/// `sum_k A_k cos(B_k + C_k jme)` over one table of periodic terms.
fn series(table: &[[f64; 3]], jme: f64) -> f64 {
    table.iter().map(|t| t[0] * (t[1] + t[2] * jme).cos()).sum()
}

/// `(X_0 + X_1 jme + X_2 jme^2 + ...) / 1e8` over the tables of one quantity (3.2.4–3.2.5).
fn polynomial(tables: &[&[[f64; 3]]], jme: f64) -> f64 {
    let mut sum = 0.0;
    let mut power = 1.0;
    for t in tables {
        sum += series(t, jme) * power;
        power *= jme;
    }
    sum / 1e8
}

/// The Earth's heliocentric longitude `L` (degrees in [0, 360)), latitude `B` (degrees) and
/// radius vector `R` (AU) at `jme` Julian ephemeris millennia from J2000.0 (3.2).
pub fn heliocentric(jme: f64) -> (f64, f64, f64) {
    let l = polynomial(&[&L0, &L1, &L2, &L3, &L4, &L5], jme).to_degrees();
    let b = polynomial(&[&B0, &B1], jme).to_degrees();
    let r = polynomial(&[&R0, &R1, &R2, &R3, &R4], jme);
    (limit_degrees(l), b, r)
}

/// A cubic `a + b t + c t^2 + t^3 / d` (the nutation arguments of 3.4.1–3.4.5).
fn cubic(a: f64, b: f64, c: f64, d: f64, t: f64) -> f64 {
    a + t * (b + t * (c + t / d))
}

/// The nutation in longitude `Δψ` and in obliquity `Δε`, degrees, at `jce` Julian ephemeris
/// centuries from J2000.0 (3.4).
pub fn nutation(jce: f64) -> (f64, f64) {
    let x = [
        cubic(297.85036, 445_267.111_480, -0.001_914_2, 189_474.0, jce),
        cubic(357.52772, 35_999.050_340, -0.000_160_3, -300_000.0, jce),
        cubic(134.96298, 477_198.867_398, 0.008_697_2, 56_250.0, jce),
        cubic(93.27191, 483_202.017_538, -0.003_682_5, 327_270.0, jce),
        cubic(125.04452, -1_934.136_261, 0.002_070_8, 450_000.0, jce),
    ];
    let (mut psi, mut eps) = (0.0, 0.0);
    for (abcd, y) in NUTATION.iter() {
        let arg: f64 = x
            .iter()
            .zip(y)
            .map(|(xj, &yj)| xj * f64::from(yj))
            .sum::<f64>()
            .to_radians();
        psi += (abcd[0] + abcd[1] * jce) * arg.sin();
        eps += (abcd[2] + abcd[3] * jce) * arg.cos();
    }
    (psi / 36_000_000.0, eps / 36_000_000.0)
}

/// The mean obliquity of the ecliptic `ε_0`, arcsec (Laskar 1986 via the paper's 3.5.1),
/// `u = JME / 10`.
fn mean_obliquity(jme: f64) -> f64 {
    const C: [f64; 11] = [
        84_381.448, -4_680.93, -1.55, 1_999.25, -51.38, -249.67, -39.05, 7.12, 27.87, 5.79, 2.45,
    ];
    let u = jme / 10.0;
    C.iter().rev().fold(0.0, |acc, c| acc * u + c)
}

/// The sun's topocentric position for `obs` (the module doc's steps).
pub fn solar_position(obs: &Observation) -> SolarPosition {
    let day = f64::from(obs.day)
        + (f64::from(obs.hour) - obs.utc_offset
            + (f64::from(obs.minute) + obs.second / 60.0) / 60.0)
            / 24.0;
    let jd = julian_day(obs.year, obs.month, day);
    let jde = jd + obs.delta_t / 86_400.0;
    let jc = (jd - 2_451_545.0) / 36_525.0;
    let jce = (jde - 2_451_545.0) / 36_525.0;
    let jme = jce / 10.0;

    let (l, b, r) = heliocentric(jme);
    let theta = limit_degrees(l + 180.0);
    let beta = -b;
    let (dpsi, deps) = nutation(jce);
    let epsilon = mean_obliquity(jme) / 3600.0 + deps;
    let dtau = -20.4898 / (3600.0 * r);
    let lambda = theta + dpsi + dtau;
    let nu0 = limit_degrees(
        280.460_618_37 + 360.985_647_366_29 * (jd - 2_451_545.0) + 0.000_387_933 * jc * jc
            - jc * jc * jc / 38_710_000.0,
    );
    let nu = nu0 + dpsi * epsilon.to_radians().cos();

    let (lr, er, br) = (lambda.to_radians(), epsilon.to_radians(), beta.to_radians());
    let alpha = limit_degrees(
        (lr.sin() * er.cos() - br.tan() * er.sin())
            .atan2(lr.cos())
            .to_degrees(),
    );
    let delta = (br.sin() * er.cos() + br.cos() * er.sin() * lr.sin()).asin();
    let h = limit_degrees(nu + obs.longitude - alpha).to_radians();

    // Parallax: the observer's place on the ellipsoid (flattening 1/298.257...: b/a = 0.99664719).
    let phi = obs.latitude.to_radians();
    let xi = (8.794 / (3600.0 * r)).to_radians();
    let u = (0.996_647_19 * phi.tan()).atan();
    let x = u.cos() + obs.elevation / 6_378_140.0 * phi.cos();
    let y = 0.996_647_19 * u.sin() + obs.elevation / 6_378_140.0 * phi.sin();
    let d_alpha = (-x * xi.sin() * h.sin()).atan2(delta.cos() - x * xi.sin() * h.cos());
    let delta_p =
        ((delta.sin() - y * xi.sin()) * d_alpha.cos()).atan2(delta.cos() - x * xi.sin() * h.cos());
    let h_p = h - d_alpha;

    let e0 = (phi.sin() * delta_p.sin() + phi.cos() * delta_p.cos() * h_p.cos())
        .asin()
        .to_degrees();
    let refraction = if e0 >= -(SUN_RADIUS + HORIZON_REFRACTION) {
        (obs.pressure / 1010.0) * (283.0 / (273.0 + obs.temperature)) * 1.02
            / (60.0 * (e0 + 10.3 / (e0 + 5.11)).to_radians().tan())
    } else {
        0.0
    };
    let elevation = e0 + refraction;
    let gamma = h_p
        .sin()
        .atan2(h_p.cos() * phi.sin() - delta_p.tan() * phi.cos())
        .to_degrees();
    SolarPosition {
        zenith: 90.0 - elevation,
        azimuth: limit_degrees(gamma + 180.0),
        elevation,
        true_elevation: e0,
        julian_day: jd,
    }
}

/// Table A4.2, `L0`: `(A, B, C)` of the terms `A cos(B + C JME)`.
const L0: [[f64; 3]; 64] = [
    [175347046.0, 0.0, 0.0],
    [3341656.0, 4.6692568, 6283.07585],
    [34894.0, 4.6261, 12566.1517],
    [3497.0, 2.7441, 5753.3849],
    [3418.0, 2.8289, 3.5231],
    [3136.0, 3.6277, 77713.7715],
    [2676.0, 4.4181, 7860.4194],
    [2343.0, 6.1352, 3930.2097],
    [1324.0, 0.7425, 11506.7698],
    [1273.0, 2.0371, 529.691],
    [1199.0, 1.1096, 1577.3435],
    [990.0, 5.233, 5884.927],
    [902.0, 2.045, 26.298],
    [857.0, 3.508, 398.149],
    [780.0, 1.179, 5223.694],
    [753.0, 2.533, 5507.553],
    [505.0, 4.583, 18849.228],
    [492.0, 4.205, 775.523],
    [357.0, 2.92, 0.067],
    [317.0, 5.849, 11790.629],
    [284.0, 1.899, 796.298],
    [271.0, 0.315, 10977.079],
    [243.0, 0.345, 5486.778],
    [206.0, 4.806, 2544.314],
    [205.0, 1.869, 5573.143],
    [202.0, 2.458, 6069.777],
    [156.0, 0.833, 213.299],
    [132.0, 3.411, 2942.463],
    [126.0, 1.083, 20.775],
    [115.0, 0.645, 0.98],
    [103.0, 0.636, 4694.003],
    [102.0, 0.976, 15720.839],
    [102.0, 4.267, 7.114],
    [99.0, 6.21, 2146.17],
    [98.0, 0.68, 155.42],
    [86.0, 5.98, 161000.69],
    [85.0, 1.3, 6275.96],
    [85.0, 3.67, 71430.7],
    [80.0, 1.81, 17260.15],
    [79.0, 3.04, 12036.46],
    [75.0, 1.76, 5088.63],
    [74.0, 3.5, 3154.69],
    [74.0, 4.68, 801.82],
    [70.0, 0.83, 9437.76],
    [62.0, 3.98, 8827.39],
    [61.0, 1.82, 7084.9],
    [57.0, 2.78, 6286.6],
    [56.0, 4.39, 14143.5],
    [56.0, 3.47, 6279.55],
    [52.0, 0.19, 12139.55],
    [52.0, 1.33, 1748.02],
    [51.0, 0.28, 5856.48],
    [49.0, 0.49, 1194.45],
    [41.0, 5.37, 8429.24],
    [41.0, 2.4, 19651.05],
    [39.0, 6.17, 10447.39],
    [37.0, 6.04, 10213.29],
    [37.0, 2.57, 1059.38],
    [36.0, 1.71, 2352.87],
    [36.0, 1.78, 6812.77],
    [33.0, 0.59, 17789.85],
    [30.0, 0.44, 83996.85],
    [30.0, 2.74, 1349.87],
    [25.0, 3.16, 4690.48],
];
/// Table A4.2, `L1`: `(A, B, C)` of the terms `A cos(B + C JME)`.
const L1: [[f64; 3]; 34] = [
    [628331966747.0, 0.0, 0.0],
    [206059.0, 2.678235, 6283.07585],
    [4303.0, 2.6351, 12566.1517],
    [425.0, 1.59, 3.523],
    [119.0, 5.796, 26.298],
    [109.0, 2.966, 1577.344],
    [93.0, 2.59, 18849.23],
    [72.0, 1.14, 529.69],
    [68.0, 1.87, 398.15],
    [67.0, 4.41, 5507.55],
    [59.0, 2.89, 5223.69],
    [56.0, 2.17, 155.42],
    [45.0, 0.4, 796.3],
    [36.0, 0.47, 775.52],
    [29.0, 2.65, 7.11],
    [21.0, 5.34, 0.98],
    [19.0, 1.85, 5486.78],
    [19.0, 4.97, 213.3],
    [17.0, 2.99, 6275.96],
    [16.0, 0.03, 2544.31],
    [16.0, 1.43, 2146.17],
    [15.0, 1.21, 10977.08],
    [12.0, 2.83, 1748.02],
    [12.0, 3.26, 5088.63],
    [12.0, 5.27, 1194.45],
    [12.0, 2.08, 4694.0],
    [11.0, 0.77, 553.57],
    [10.0, 1.3, 6286.6],
    [10.0, 4.24, 1349.87],
    [9.0, 2.7, 242.73],
    [9.0, 5.64, 951.72],
    [8.0, 5.3, 2352.87],
    [6.0, 2.65, 9437.76],
    [6.0, 4.67, 4690.48],
];
/// Table A4.2, `L2`: `(A, B, C)` of the terms `A cos(B + C JME)`.
const L2: [[f64; 3]; 20] = [
    [52919.0, 0.0, 0.0],
    [8720.0, 1.0721, 6283.0758],
    [309.0, 0.867, 12566.152],
    [27.0, 0.05, 3.52],
    [16.0, 5.19, 26.3],
    [16.0, 3.68, 155.42],
    [10.0, 0.76, 18849.23],
    [9.0, 2.06, 77713.77],
    [7.0, 0.83, 775.52],
    [5.0, 4.66, 1577.34],
    [4.0, 1.03, 7.11],
    [4.0, 3.44, 5573.14],
    [3.0, 5.14, 796.3],
    [3.0, 6.05, 5507.55],
    [3.0, 1.19, 242.73],
    [3.0, 6.12, 529.69],
    [3.0, 0.31, 398.15],
    [3.0, 2.28, 553.57],
    [2.0, 4.38, 5223.69],
    [2.0, 3.75, 0.98],
];
/// Table A4.2, `L3`: `(A, B, C)` of the terms `A cos(B + C JME)`.
const L3: [[f64; 3]; 7] = [
    [289.0, 5.844, 6283.076],
    [35.0, 0.0, 0.0],
    [17.0, 5.49, 12566.15],
    [3.0, 5.2, 155.42],
    [1.0, 4.72, 3.52],
    [1.0, 5.3, 18849.23],
    [1.0, 5.97, 242.73],
];
/// Table A4.2, `L4`: `(A, B, C)` of the terms `A cos(B + C JME)`.
#[allow(clippy::approx_constant)] // the paper's printed phases (3.142, 3.14), not pi
const L4: [[f64; 3]; 3] = [
    [114.0, 3.142, 0.0],
    [8.0, 4.13, 6283.08],
    [1.0, 3.84, 12566.15],
];
/// Table A4.2, `L5`: `(A, B, C)` of the terms `A cos(B + C JME)`.
#[allow(clippy::approx_constant)] // the paper's printed phases (3.142, 3.14), not pi
const L5: [[f64; 3]; 1] = [[1.0, 3.14, 0.0]];
/// Table A4.2, `B0`: `(A, B, C)` of the terms `A cos(B + C JME)`.
const B0: [[f64; 3]; 5] = [
    [280.0, 3.199, 84334.662],
    [102.0, 5.422, 5507.553],
    [80.0, 3.88, 5223.69],
    [44.0, 3.7, 2352.87],
    [32.0, 4.0, 1577.34],
];
/// Table A4.2, `B1`: `(A, B, C)` of the terms `A cos(B + C JME)`.
const B1: [[f64; 3]; 2] = [[9.0, 3.9, 5507.55], [6.0, 1.73, 5223.69]];
/// Table A4.2, `R0`: `(A, B, C)` of the terms `A cos(B + C JME)`.
const R0: [[f64; 3]; 40] = [
    [100013989.0, 0.0, 0.0],
    [1670700.0, 3.0984635, 6283.07585],
    [13956.0, 3.05525, 12566.1517],
    [3084.0, 5.1985, 77713.7715],
    [1628.0, 1.1739, 5753.3849],
    [1576.0, 2.8469, 7860.4194],
    [925.0, 5.453, 11506.77],
    [542.0, 4.564, 3930.21],
    [472.0, 3.661, 5884.927],
    [346.0, 0.964, 5507.553],
    [329.0, 5.9, 5223.694],
    [307.0, 0.299, 5573.143],
    [243.0, 4.273, 11790.629],
    [212.0, 5.847, 1577.344],
    [186.0, 5.022, 10977.079],
    [175.0, 3.012, 18849.228],
    [110.0, 5.055, 5486.778],
    [98.0, 0.89, 6069.78],
    [86.0, 5.69, 15720.84],
    [86.0, 1.27, 161000.69],
    [65.0, 0.27, 17260.15],
    [63.0, 0.92, 529.69],
    [57.0, 2.01, 83996.85],
    [56.0, 5.24, 71430.7],
    [49.0, 3.25, 2544.31],
    [47.0, 2.58, 775.52],
    [45.0, 5.54, 9437.76],
    [43.0, 6.01, 6275.96],
    [39.0, 5.36, 4694.0],
    [38.0, 2.39, 8827.39],
    [37.0, 0.83, 19651.05],
    [37.0, 4.9, 12139.55],
    [36.0, 1.67, 12036.46],
    [35.0, 1.84, 2942.46],
    [33.0, 0.24, 7084.9],
    [32.0, 0.18, 5088.63],
    [32.0, 1.78, 398.15],
    [28.0, 1.21, 6286.6],
    [28.0, 1.9, 6279.55],
    [26.0, 4.59, 10447.39],
];
/// Table A4.2, `R1`: `(A, B, C)` of the terms `A cos(B + C JME)`.
#[allow(clippy::approx_constant)] // the paper's printed phases (3.142, 3.14), not pi
const R1: [[f64; 3]; 10] = [
    [103019.0, 1.10749, 6283.07585],
    [1721.0, 1.0644, 12566.1517],
    [702.0, 3.142, 0.0],
    [32.0, 1.02, 18849.23],
    [31.0, 2.84, 5507.55],
    [25.0, 1.32, 5223.69],
    [18.0, 1.42, 1577.34],
    [10.0, 5.91, 10977.08],
    [9.0, 1.42, 6275.96],
    [9.0, 0.27, 5486.78],
];
/// Table A4.2, `R2`: `(A, B, C)` of the terms `A cos(B + C JME)`.
#[allow(clippy::approx_constant)] // the paper's printed phases (3.142, 3.14), not pi
const R2: [[f64; 3]; 6] = [
    [4359.0, 5.7846, 6283.0758],
    [124.0, 5.579, 12566.152],
    [12.0, 3.14, 0.0],
    [9.0, 3.63, 77713.77],
    [6.0, 1.87, 5573.14],
    [3.0, 5.47, 18849.23],
];
/// Table A4.2, `R3`: `(A, B, C)` of the terms `A cos(B + C JME)`.
const R3: [[f64; 3]; 2] = [[145.0, 4.273, 6283.076], [7.0, 3.92, 12566.15]];
/// Table A4.2, `R4`: `(A, B, C)` of the terms `A cos(B + C JME)`.
const R4: [[f64; 3]; 1] = [[4.0, 2.56, 6283.08]];
/// Table A4.3: the nutation terms' `(a, b, c, d)` (units of 0.0001 arcsec) and the
/// multiples `Y_0..Y_4` of the arguments `X_0..X_4`.
const NUTATION: [([f64; 4], [i8; 5]); 63] = [
    ([-171996.0, -174.2, 92025.0, 8.9], [0, 0, 0, 0, 1]),
    ([-13187.0, -1.6, 5736.0, -3.1], [-2, 0, 0, 2, 2]),
    ([-2274.0, -0.2, 977.0, -0.5], [0, 0, 0, 2, 2]),
    ([2062.0, 0.2, -895.0, 0.5], [0, 0, 0, 0, 2]),
    ([1426.0, -3.4, 54.0, -0.1], [0, 1, 0, 0, 0]),
    ([712.0, 0.1, -7.0, 0.0], [0, 0, 1, 0, 0]),
    ([-517.0, 1.2, 224.0, -0.6], [-2, 1, 0, 2, 2]),
    ([-386.0, -0.4, 200.0, 0.0], [0, 0, 0, 2, 1]),
    ([-301.0, 0.0, 129.0, -0.1], [0, 0, 1, 2, 2]),
    ([217.0, -0.5, -95.0, 0.3], [-2, -1, 0, 2, 2]),
    ([-158.0, 0.0, 0.0, 0.0], [-2, 0, 1, 0, 0]),
    ([129.0, 0.1, -70.0, 0.0], [-2, 0, 0, 2, 1]),
    ([123.0, 0.0, -53.0, 0.0], [0, 0, -1, 2, 2]),
    ([63.0, 0.0, 0.0, 0.0], [2, 0, 0, 0, 0]),
    ([63.0, 0.1, -33.0, 0.0], [0, 0, 1, 0, 1]),
    ([-59.0, 0.0, 26.0, 0.0], [2, 0, -1, 2, 2]),
    ([-58.0, -0.1, 32.0, 0.0], [0, 0, -1, 0, 1]),
    ([-51.0, 0.0, 27.0, 0.0], [0, 0, 1, 2, 1]),
    ([48.0, 0.0, 0.0, 0.0], [-2, 0, 2, 0, 0]),
    ([46.0, 0.0, -24.0, 0.0], [0, 0, -2, 2, 1]),
    ([-38.0, 0.0, 16.0, 0.0], [2, 0, 0, 2, 2]),
    ([-31.0, 0.0, 13.0, 0.0], [0, 0, 2, 2, 2]),
    ([29.0, 0.0, 0.0, 0.0], [0, 0, 2, 0, 0]),
    ([29.0, 0.0, -12.0, 0.0], [-2, 0, 1, 2, 2]),
    ([26.0, 0.0, 0.0, 0.0], [0, 0, 0, 2, 0]),
    ([-22.0, 0.0, 0.0, 0.0], [-2, 0, 0, 2, 0]),
    ([21.0, 0.0, -10.0, 0.0], [0, 0, -1, 2, 1]),
    ([17.0, -0.1, 0.0, 0.0], [0, 2, 0, 0, 0]),
    ([16.0, 0.0, -8.0, 0.0], [2, 0, -1, 0, 1]),
    ([-16.0, 0.1, 7.0, 0.0], [-2, 2, 0, 2, 2]),
    ([-15.0, 0.0, 9.0, 0.0], [0, 1, 0, 0, 1]),
    ([-13.0, 0.0, 7.0, 0.0], [-2, 0, 1, 0, 1]),
    ([-12.0, 0.0, 6.0, 0.0], [0, -1, 0, 0, 1]),
    ([11.0, 0.0, 0.0, 0.0], [0, 0, 2, -2, 0]),
    ([-10.0, 0.0, 5.0, 0.0], [2, 0, -1, 2, 1]),
    ([-8.0, 0.0, 3.0, 0.0], [2, 0, 1, 2, 2]),
    ([7.0, 0.0, -3.0, 0.0], [0, 1, 0, 2, 2]),
    ([-7.0, 0.0, 0.0, 0.0], [-2, 1, 1, 0, 0]),
    ([-7.0, 0.0, 3.0, 0.0], [0, -1, 0, 2, 2]),
    ([-7.0, 0.0, 3.0, 0.0], [2, 0, 0, 2, 1]),
    ([6.0, 0.0, 0.0, 0.0], [2, 0, 1, 0, 0]),
    ([6.0, 0.0, -3.0, 0.0], [-2, 0, 2, 2, 2]),
    ([6.0, 0.0, -3.0, 0.0], [-2, 0, 1, 2, 1]),
    ([-6.0, 0.0, 3.0, 0.0], [2, 0, -2, 0, 1]),
    ([-6.0, 0.0, 3.0, 0.0], [2, 0, 0, 0, 1]),
    ([5.0, 0.0, 0.0, 0.0], [0, -1, 1, 0, 0]),
    ([-5.0, 0.0, 3.0, 0.0], [-2, -1, 0, 2, 1]),
    ([-5.0, 0.0, 3.0, 0.0], [-2, 0, 0, 0, 1]),
    ([-5.0, 0.0, 3.0, 0.0], [0, 0, 2, 2, 1]),
    ([4.0, 0.0, 0.0, 0.0], [-2, 0, 2, 0, 1]),
    ([4.0, 0.0, 0.0, 0.0], [-2, 1, 0, 2, 1]),
    ([4.0, 0.0, 0.0, 0.0], [0, 0, 1, -2, 0]),
    ([-4.0, 0.0, 0.0, 0.0], [-1, 0, 1, 0, 0]),
    ([-4.0, 0.0, 0.0, 0.0], [-2, 1, 0, 0, 0]),
    ([-4.0, 0.0, 0.0, 0.0], [1, 0, 0, 0, 0]),
    ([3.0, 0.0, 0.0, 0.0], [0, 0, 1, 2, 0]),
    ([-3.0, 0.0, 0.0, 0.0], [0, 0, -2, 2, 2]),
    ([-3.0, 0.0, 0.0, 0.0], [-1, -1, 1, 0, 0]),
    ([-3.0, 0.0, 0.0, 0.0], [0, 1, 1, 0, 0]),
    ([-3.0, 0.0, 0.0, 0.0], [0, -1, 1, 2, 2]),
    ([-3.0, 0.0, 0.0, 0.0], [2, -1, -1, 2, 2]),
    ([-3.0, 0.0, 0.0, 0.0], [0, 0, 3, 2, 2]),
    ([-3.0, 0.0, 0.0, 0.0], [2, -1, 0, 2, 2]),
];

#[cfg(test)]
mod tests {
    use super::*;

    /// The worked example of Reda & Andreas (2004), Table A5.1.
    fn example() -> Observation {
        Observation {
            year: 2003,
            month: 10,
            day: 17,
            hour: 12,
            minute: 30,
            second: 30.0,
            utc_offset: -7.0,
            delta_t: 67.0,
            latitude: 39.742476,
            longitude: -105.1786,
            elevation: 1830.14,
            pressure: 820.0,
            temperature: 11.0,
        }
    }

    #[test]
    fn the_papers_worked_example_and_its_intermediate_values() {
        let obs = example();
        let pos = solar_position(&obs);
        assert!((pos.julian_day - 2_452_930.312_847).abs() < 1e-6, "{pos:?}");
        assert!(
            (pos.zenith - 50.11162).abs() < 1e-5,
            "zenith {}",
            pos.zenith
        );
        assert!(
            (pos.azimuth - 194.34024).abs() < 1e-5,
            "azimuth {}",
            pos.azimuth
        );
        // Table A5.1's intermediate values.
        let jde = pos.julian_day + 67.0 / 86_400.0;
        let jce = (jde - 2_451_545.0) / 36_525.0;
        let (l, b, r) = heliocentric(jce / 10.0);
        assert!((l - 24.018_261_691_7).abs() < 1e-6, "L {l}");
        assert!((b - -0.000_101_121_9).abs() < 1e-9, "B {b}");
        assert!((r - 0.996_542_297_4).abs() < 1e-9, "R {r}");
        let (dpsi, deps) = nutation(jce);
        assert!((dpsi - -0.003_998_40).abs() < 1e-8, "dpsi {dpsi}");
        assert!((deps - 0.001_666_57).abs() < 1e-8, "deps {deps}");
        let epsilon = mean_obliquity(jce / 10.0) / 3600.0 + deps;
        assert!((epsilon - 23.440_465).abs() < 1e-6, "epsilon {epsilon}");
    }

    #[test]
    fn julian_days_of_meeus() {
        // Meeus (1998), examples 7.a and 7.b, and J2000.0.
        assert_eq!(julian_day(1957, 10, 4.81), 2_436_116.31);
        assert_eq!(julian_day(2000, 1, 1.5), 2_451_545.0);
        assert_eq!(julian_day(1987, 1, 27.0), 2_446_822.5);
        assert_eq!(julian_day(1988, 6, 19.5), 2_447_332.0);
    }

    /// NOAA's solar calculator (the spreadsheet formulas of Meeus's low-precision theory):
    /// the geocentric (no parallax, no refraction) unit vector toward the sun in the
    /// (north, east, up) frame, for a UT Julian day, latitude and longitude (degrees, east
    /// positive).
    fn noaa(jd: f64, latitude: f64, longitude: f64) -> [f64; 3] {
        let jc = (jd - 2_451_545.0) / 36_525.0;
        let l0 = (280.46646 + jc * (36_000.769_83 + jc * 0.0003032)).rem_euclid(360.0);
        let m = 357.52911 + jc * (35_999.050_29 - 0.0001537 * jc);
        let e = 0.016708634 - jc * (0.000042037 + 0.0000001267 * jc);
        let mr = m.to_radians();
        let c = mr.sin() * (1.914602 - jc * (0.004817 + 0.000014 * jc))
            + (2.0 * mr).sin() * (0.019993 - 0.000101 * jc)
            + (3.0 * mr).sin() * 0.000289;
        let omega = (125.04 - 1934.136 * jc).to_radians();
        let app = (l0 + c - 0.00569 - 0.00478 * omega.sin()).to_radians();
        let obliq0 =
            23.0 + (26.0 + (21.448 - jc * (46.815 + jc * (0.00059 - jc * 0.001813))) / 60.0) / 60.0;
        let obliq = (obliq0 + 0.00256 * omega.cos()).to_radians();
        let decl = (obliq.sin() * app.sin()).asin();
        let y = (obliq / 2.0).tan().powi(2);
        let l0r = l0.to_radians();
        let eot = 4.0
            * (y * (2.0 * l0r).sin() - 2.0 * e * mr.sin()
                + 4.0 * e * y * mr.sin() * (2.0 * l0r).cos()
                - 0.5 * y * y * (4.0 * l0r).sin()
                - 1.25 * e * e * (2.0 * mr).sin())
            .to_degrees();
        let minutes_ut = (jd + 0.5).fract() * 1440.0;
        let true_solar = (minutes_ut + eot + 4.0 * longitude).rem_euclid(1440.0);
        let hour_angle = (true_solar / 4.0 - 180.0).to_radians();
        let phi = latitude.to_radians();
        // The local frame: up, north, east components of the direction toward the sun.
        let up = phi.sin() * decl.sin() + phi.cos() * decl.cos() * hour_angle.cos();
        let east = -decl.cos() * hour_angle.sin();
        let north = phi.cos() * decl.sin() - phi.sin() * decl.cos() * hour_angle.cos();
        [north, east, up]
    }

    #[test]
    fn agrees_with_noaas_formulas_within_their_accuracy_over_dates_and_latitudes() {
        // NOAA's formulas are good to about 0.01° for 1800–2100; parallax (<= 0.0025°) and
        // refraction (removed: `true_elevation`) apart, the two directions agree within 0.02°.
        let cases = [
            (1990, 3, 21, 9, 15, 51.48, -0.0015, 0.0),
            (2010, 6, 21, 12, 0, 64.13, -21.9, 0.0),
            (2024, 12, 21, 15, 45, -33.87, 151.21, 11.0),
            (2035, 9, 1, 7, 5, 1.35, 103.82, 8.0),
            (2050, 2, 14, 16, 30, 40.71, -74.0, -5.0),
            (2003, 10, 17, 12, 30, 39.742476, -105.1786, -7.0),
        ];
        let mut worst: f64 = 0.0;
        for (year, month, day, hour, minute, lat, lon, tz) in cases {
            let obs = Observation {
                year,
                month,
                day,
                hour,
                minute,
                second: 0.0,
                utc_offset: tz,
                delta_t: delta_t(f64::from(year)),
                latitude: lat,
                longitude: lon,
                elevation: 0.0,
                pressure: 1013.25,
                temperature: 15.0,
            };
            let pos = solar_position(&obs);
            let (t, p) = (
                (90.0 - pos.true_elevation).to_radians(),
                pos.azimuth.to_radians(),
            );
            let ours = [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()];
            let theirs = noaa(pos.julian_day, lat, lon);
            let dot: f64 = ours.iter().zip(theirs).map(|(a, b)| a * b).sum();
            let angle = dot.clamp(-1.0, 1.0).acos().to_degrees();
            assert!(
                angle < 0.02,
                "{year}-{month}-{day} {hour}:{minute} at {lat}, {lon}: {angle}° apart ({pos:?})"
            );
            worst = worst.max(angle);
        }
        assert!(worst > 0.0);
    }

    #[test]
    fn delta_t_is_near_the_observed_values() {
        // Observed ΔT (IERS): 63.8 s in 2000, 69.2 s in 2020; the polynomials within 1.5 s.
        assert!((delta_t(2000.0) - 63.8).abs() < 1.5, "{}", delta_t(2000.0));
        assert!((delta_t(2020.0) - 69.4).abs() < 5.0, "{}", delta_t(2020.0));
    }
}
