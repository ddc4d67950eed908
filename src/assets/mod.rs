//! Reads the asset set (surfaces, cars, tracks) from RON files, either the copy embedded in
//! the binary or a directory, validates it with errors that name the file, the field and the
//! problem, and computes the content fingerprint every peer must match. Hands parsed specs to
//! `sim` as a `RaceSetup`.
//! May import: sim (spec types, SetupDesc), ron, serde, thiserror, std::fs.

pub(crate) mod embedded;
pub(crate) mod road;
pub(crate) mod track_file;

pub use crate::sim::validate::SpecError;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::sim::hash::hash_value;
use crate::sim::race_control::StartRules;
use crate::sim::setup::SetupDesc;
use crate::sim::surface::SurfaceSpec;
use crate::sim::track::TrackSpec;
use crate::sim::vehicle::spec::CarSpec;
use crate::sim::vehicle::CarModel;
use crate::sim::{CarEntry, Driver, RaceSetup};

/// Largest asset file read (bytes).
pub const MAX_FILE_BYTES: u64 = 16 * 1024 * 1024;
/// Most files of one kind in an asset directory.
pub const MAX_FILES: usize = 256;

use embedded::{CARS as EMBEDDED_CARS, SURFACES as EMBEDDED_SURFACES, TRACKS as EMBEDDED_TRACKS};

/// Why assets could not be loaded or used.
#[derive(Debug, Error)]
pub enum AssetError {
    /// A file could not be read.
    #[error("{path}: cannot read: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        error: std::io::Error,
    },
    /// A file is larger than the cap.
    #[error("{path}: {size} bytes is more than the {MAX_FILE_BYTES}-byte limit for an asset file")]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size.
        size: u64,
    },
    /// A directory holds more files than the cap.
    #[error("{path}: more than {MAX_FILES} asset files")]
    TooMany {
        /// The directory.
        path: PathBuf,
    },
    /// A file is not valid RON for its kind.
    #[error("{path}:{line}:{column}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// Line (1-based).
        line: usize,
        /// Column (1-based).
        column: usize,
        /// What the parser says.
        message: String,
    },
    /// A file parsed but a field is invalid.
    #[error("{path}: {error}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Field and problem.
        error: SpecError,
    },
    /// Two files define the same name, or a name differs from its file stem.
    #[error("{path}: {problem}")]
    Naming {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// A track that is not in the set.
    #[error("unknown track {name:?}; available: {available}")]
    UnknownTrack {
        /// Name asked for.
        name: String,
        /// Names available.
        available: String,
    },
    /// More than one lap asked of a point-to-point track.
    #[error("track {track:?} is point-to-point: it is raced once (laps 1), not {laps}")]
    StageLaps {
        /// The track.
        track: String,
        /// Laps asked for.
        laps: u8,
    },
    /// A car that is not in the set.
    #[error("unknown car {name:?}; available: {available}")]
    UnknownCar {
        /// Name asked for.
        name: String,
        /// Names available.
        available: String,
    },
}

/// The loaded, validated asset set.
#[derive(Clone, Debug, PartialEq)]
pub struct Assets {
    /// Surfaces and contact table.
    pub surfaces: SurfaceSpec,
    /// Cars by name.
    pub cars: BTreeMap<String, CarSpec>,
    /// Tracks by name.
    pub tracks: BTreeMap<String, TrackSpec>,
}

fn parse<T: serde::de::DeserializeOwned>(path: &Path, text: &str) -> Result<T, AssetError> {
    let options = ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
    options.from_str(text).map_err(|e| AssetError::Parse {
        path: path.to_path_buf(),
        line: e.span.start.line,
        column: e.span.start.col,
        message: e.code.to_string(),
    })
}

/// Reads an asset file as text, refused before reading when it is over [`MAX_FILE_BYTES`].
#[doc(hidden)]
pub fn read_capped(path: &Path) -> Result<String, AssetError> {
    let meta = std::fs::metadata(path).map_err(|source| AssetError::Io {
        path: path.into(),
        error: source,
    })?;
    if meta.len() > MAX_FILE_BYTES {
        return Err(AssetError::TooLarge {
            path: path.into(),
            size: meta.len(),
        });
    }
    std::fs::read_to_string(path).map_err(|source| AssetError::Io {
        path: path.into(),
        error: source,
    })
}

fn ron_files(dir: &Path) -> Result<Vec<PathBuf>, AssetError> {
    let entries = std::fs::read_dir(dir).map_err(|source| AssetError::Io {
        path: dir.into(),
        error: source,
    })?;
    let mut files = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|source| AssetError::Io {
            path: dir.into(),
            error: source,
        })?;
        let path = entry.path();
        if path.extension().is_some_and(|e| e == "ron") {
            files.push(path);
            if files.len() > MAX_FILES {
                return Err(AssetError::TooMany { path: dir.into() });
            }
        }
    }
    files.sort();
    Ok(files)
}

/// Reads one track file: parses it, generates its road if it has one, and validates the
/// result against the surface table. Returns facts about the road for `track check`.
#[doc(hidden)]
pub fn read_track(
    path: &Path,
    text: &str,
    table: &crate::sim::surface::SurfaceTable,
) -> Result<(TrackSpec, Option<road::RoadInfo>), AssetError> {
    let invalid = |error| AssetError::Invalid {
        path: path.into(),
        error,
    };
    let file: track_file::TrackFile = parse(path, text)?;
    let (track, info) = file.into_track(&|s| table.id(s).is_some()).map_err(invalid)?;
    track.validate(table).map_err(invalid)?;
    Ok((track, info))
}

/// Adds a car or track read from `path` under `name`, which must be the file's stem and not
/// taken already (the error names the first file too).
fn insert_named<T>(
    map: &mut BTreeMap<String, (PathBuf, T)>,
    kind: &str,
    name: String,
    path: PathBuf,
    value: T,
) -> Result<(), AssetError> {
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or_default();
    if name != stem {
        return Err(AssetError::Naming {
            problem: format!("name {name:?} differs from the file name"),
            path,
        });
    }
    if let Some((first, _)) = map.get(&name) {
        return Err(AssetError::Naming {
            problem: format!("a second {kind} named {name:?} (the first is {})", first.display()),
            path,
        });
    }
    map.insert(name, (path, value));
    Ok(())
}

/// Reads one car file and validates it against the surface table.
#[doc(hidden)]
pub fn read_car(path: &Path, text: &str, table: &crate::sim::surface::SurfaceTable) -> Result<CarSpec, AssetError> {
    let car: CarSpec = parse(path, text)?;
    CarModel::new(&car, table).map_err(|error| AssetError::Invalid {
        path: path.into(),
        error,
    })?;
    Ok(car)
}

impl Assets {
    /// The asset set compiled into the binary.
    pub fn embedded() -> Result<Assets, AssetError> {
        let surfaces = parse(Path::new("surfaces.ron"), EMBEDDED_SURFACES)?;
        let cars = EMBEDDED_CARS
            .iter()
            .map(|(p, t)| (PathBuf::from(p), t.to_string()))
            .collect();
        let tracks = EMBEDDED_TRACKS
            .iter()
            .map(|(p, t)| (PathBuf::from(p), t.to_string()))
            .collect();
        Self::assemble(surfaces, Path::new("surfaces.ron"), cars, tracks)
    }

    /// Loads `DIR/surfaces.ron`, `DIR/cars/*.ron` and `DIR/tracks/*.ron`.
    pub fn load_dir(dir: &Path) -> Result<Assets, AssetError> {
        let surfaces_path = dir.join("surfaces.ron");
        let surfaces = parse(&surfaces_path, &read_capped(&surfaces_path)?)?;
        let read_all = |sub: &str| -> Result<Vec<(PathBuf, String)>, AssetError> {
            ron_files(&dir.join(sub))?
                .into_iter()
                .map(|p| read_capped(&p).map(|t| (p, t)))
                .collect()
        };
        Self::assemble(surfaces, &surfaces_path, read_all("cars")?, read_all("tracks")?)
    }

    /// The embedded set, with `folder`'s cars and tracks next to it when one is given (the
    /// command line's `--assets DIR`; see [`Assets::embedded_with`]).
    pub fn with_folder(folder: Option<&Path>) -> Result<Assets, AssetError> {
        match folder {
            Some(dir) => Assets::embedded_with(dir),
            None => Assets::embedded(),
        }
    }

    /// The embedded set with a folder of one's own next to it: `DIR/cars/*.ron` and
    /// `DIR/tracks/*.ron` (either folder may be missing) join the embedded cars and tracks; a
    /// name the set already has is an error naming both files. Surfaces stay the embedded ones.
    pub fn embedded_with(dir: &Path) -> Result<Assets, AssetError> {
        if !dir.is_dir() {
            return Err(AssetError::Io {
                path: dir.into(),
                error: std::io::Error::new(std::io::ErrorKind::NotFound, "not a directory"),
            });
        }
        let surfaces = parse(Path::new("surfaces.ron"), EMBEDDED_SURFACES)?;
        let read_all = |sub: &str, embedded: &[(&str, &str)]| -> Result<Vec<(PathBuf, String)>, AssetError> {
            let mut files: Vec<(PathBuf, String)> = embedded
                .iter()
                .map(|(p, t)| (PathBuf::from(p), t.to_string()))
                .collect();
            let folder = dir.join(sub);
            if folder.is_dir() {
                for p in ron_files(&folder)? {
                    let text = read_capped(&p)?;
                    files.push((p, text));
                }
            }
            Ok(files)
        };
        Self::assemble(
            surfaces,
            Path::new("surfaces.ron"),
            read_all("cars", EMBEDDED_CARS)?,
            read_all("tracks", EMBEDDED_TRACKS)?,
        )
    }

    fn assemble(
        surfaces: SurfaceSpec,
        surfaces_path: &Path,
        car_files: Vec<(PathBuf, String)>,
        track_files: Vec<(PathBuf, String)>,
    ) -> Result<Assets, AssetError> {
        let table = surfaces.resolve().map_err(|error| AssetError::Invalid {
            path: surfaces_path.into(),
            error,
        })?;
        let mut cars = BTreeMap::new();
        for (path, text) in car_files {
            let car = read_car(&path, &text, &table)?;
            insert_named(&mut cars, "car", car.name.clone(), path, car)?;
        }
        let mut tracks = BTreeMap::new();
        for (path, text) in track_files {
            let (track, _) = read_track(&path, &text, &table)?;
            insert_named(&mut tracks, "track", track.name.clone(), path, track)?;
        }
        let cars = cars.into_iter().map(|(k, (_, c))| (k, c)).collect();
        let tracks = tracks.into_iter().map(|(k, (_, t))| (k, t)).collect();
        Ok(Assets { surfaces, cars, tracks })
    }

    /// Hash of the canonical bytes of the whole set (parsed values, names in sorted order),
    /// so formatting and comments do not change it but any value does.
    pub fn fingerprint(&self) -> u64 {
        let cars: Vec<&CarSpec> = self.cars.values().collect();
        let tracks: Vec<&TrackSpec> = self.tracks.values().collect();
        hash_value(&(&self.surfaces, cars, tracks))
    }

    /// Hash of what one race reads from the set: the surfaces, its track and its cars in slot
    /// order (an unknown name hashes as absent). Replays and ghosts carry this one, so adding
    /// a track or car to the set leaves them playable.
    pub fn race_fingerprint(&self, desc: &SetupDesc) -> u64 {
        let cars: Vec<Option<&CarSpec>> = desc.cars.iter().map(|(c, _)| self.cars.get(c)).collect();
        hash_value(&(&self.surfaces, self.tracks.get(&desc.track), cars))
    }

    /// `laps`, or 1 on a point-to-point track (raced once), for callers that race a fixed
    /// number of laps on any track; an unknown track keeps `laps` (the setup names it).
    pub fn laps_on(&self, track: &str, laps: u8) -> u8 {
        match self.tracks.get(track) {
            Some(t) if t.point_to_point => 1,
            _ => laps,
        }
    }

    /// A track by name.
    pub fn track(&self, name: &str) -> Result<&TrackSpec, AssetError> {
        self.tracks.get(name).ok_or_else(|| AssetError::UnknownTrack {
            name: name.into(),
            available: self.tracks.keys().cloned().collect::<Vec<_>>().join(", "),
        })
    }

    /// A car by name.
    pub fn car(&self, name: &str) -> Result<&CarSpec, AssetError> {
        self.cars.get(name).ok_or_else(|| AssetError::UnknownCar {
            name: name.into(),
            available: self.cars.keys().cloned().collect::<Vec<_>>().join(", "),
        })
    }

    /// Builds the race a wire [`SetupDesc`] describes (a host's setup, a replay's header) from
    /// these assets: an unknown track or car is an error naming it.
    pub fn setup_of(&self, desc: &SetupDesc) -> Result<RaceSetup, AssetError> {
        let cars: Vec<(&str, Driver)> = desc
            .cars
            .iter()
            .map(|(c, bot)| (c.as_str(), if *bot { Driver::Bot } else { Driver::Human }))
            .collect();
        let mut setup = self.setup(&desc.track, &cars, desc.laps)?;
        setup.start = desc.start;
        Ok(setup)
    }

    /// A race setup: `cars[i]` is the car name and driver of slot i; no countdown (set
    /// `start` for one).
    pub fn setup(&self, track: &str, cars: &[(&str, Driver)], laps: u8) -> Result<RaceSetup, AssetError> {
        let track = self.track(track)?.clone();
        if track.point_to_point && laps != 1 {
            return Err(AssetError::StageLaps {
                track: track.name.clone(),
                laps,
            });
        }
        let cars = cars
            .iter()
            .map(|(name, driver)| {
                Ok(CarEntry {
                    car: self.car(name)?.clone(),
                    driver: *driver,
                })
            })
            .collect::<Result<Vec<_>, AssetError>>()?;
        Ok(RaceSetup {
            track,
            surfaces: self.surfaces.clone(),
            cars,
            laps,
            start: StartRules::NONE,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_assets_load_and_validate() {
        let a = Assets::embedded().unwrap();
        assert!(a.cars.len() >= 2);
        assert!(a.tracks.contains_key("circuit") && a.tracks.contains_key("arena"));
        assert_eq!(a.fingerprint(), Assets::embedded().unwrap().fingerprint());
    }

    #[test]
    fn a_bad_field_names_the_file_and_field() {
        let text = EMBEDDED_CARS[0].1.replace("radius: 0.33", "radius: -1.0");
        let err = Assets::assemble(
            parse(Path::new("s.ron"), EMBEDDED_SURFACES).unwrap(),
            Path::new("s.ron"),
            vec![(PathBuf::from("cars/coupe.ron"), text)],
            vec![],
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("cars/coupe.ron") && err.contains("wheel_defaults.radius"),
            "{err}"
        );
    }

    #[test]
    fn a_syntax_error_names_the_line() {
        let err = parse::<CarSpec>(Path::new("cars/x.ron"), "(\n name: \"x\",\n chassis: [oops],\n)")
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("cars/x.ron:3:"), "{err}");
    }

    #[test]
    fn fingerprint_follows_values_not_formatting() {
        let a = Assets::embedded().unwrap();
        let mut b = a.clone();
        b.cars.get_mut("coupe").unwrap().drag += 0.01;
        assert_ne!(a.fingerprint(), b.fingerprint());
    }

    #[test]
    fn a_cars_sound_is_validated_and_in_no_fingerprint() {
        let assets = Assets::embedded().unwrap();
        let coupe = assets.car("coupe").unwrap();
        assert_eq!(coupe.sound.cylinders, 8, "the shipped file's sound is read");
        let load = |text: String| {
            Assets::assemble(
                parse(Path::new("s.ron"), EMBEDDED_SURFACES).unwrap(),
                Path::new("s.ron"),
                vec![(PathBuf::from("cars/coupe.ron"), text)],
                EMBEDDED_TRACKS
                    .iter()
                    .map(|(p, t)| (PathBuf::from(p), t.to_string()))
                    .collect(),
            )
        };
        let coupe_text = EMBEDDED_CARS.iter().find(|(p, _)| p.contains("coupe")).unwrap().1;
        for bad in ["cylinders: 0", "cylinders: 17"] {
            let err = load(coupe_text.replace("cylinders: 8", bad)).unwrap_err().to_string();
            assert!(err.contains("sound.cylinders") && err.contains("1 to 16"), "{err}");
        }
        let err = load(coupe_text.replace("timbre: V", "timbre: Turbine"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("cars/coupe.ron"), "{err}");
        // Another voice, the same race: neither fingerprint moves.
        let quieter = load(coupe_text.replace("cylinders: 8, timbre: V", "cylinders: 6, timbre: Inline")).unwrap();
        let before = load(coupe_text.to_string()).unwrap();
        assert_eq!(before.fingerprint(), quieter.fingerprint());
        let setup = |a: &Assets| {
            a.setup("arena", &[("coupe", crate::sim::Driver::Bot)], 1)
                .unwrap()
                .fingerprint()
        };
        assert_eq!(setup(&before), setup(&quieter));
        assert_ne!(before.car("coupe").unwrap().sound, quieter.car("coupe").unwrap().sound);
    }

    #[test]
    fn drawn_scenery_is_in_no_fingerprint_and_solid_scenery_is() {
        let load = |circuit: String| {
            let tracks = EMBEDDED_TRACKS.iter().map(|(p, t)| {
                let text = if p.contains("circuit") {
                    circuit.clone()
                } else {
                    t.to_string()
                };
                (PathBuf::from(p), text)
            });
            Assets::assemble(
                parse(Path::new("s.ron"), EMBEDDED_SURFACES).unwrap(),
                Path::new("s.ron"),
                EMBEDDED_CARS
                    .iter()
                    .map(|(p, t)| (PathBuf::from(p), t.to_string()))
                    .collect(),
                tracks.collect(),
            )
        };
        let text = EMBEDDED_TRACKS.iter().find(|(p, _)| p.contains("circuit")).unwrap().1;
        let dressed = load(text.to_string()).unwrap();
        assert!(
            dressed.track("circuit").unwrap().scenery.len() > 100,
            "the shipped circuit is dressed"
        );
        // Without its drawn-only rows (boards, woods) the circuit is the same race: neither
        // fingerprint moves.
        let start = text.find("            (kind: Banner").unwrap();
        let end = text.find("        ],\n        gates").unwrap();
        let bare = load(format!("{}{}", &text[..start], &text[end..])).unwrap();
        let kinds = |a: &Assets| {
            let mut k: Vec<_> = a.track("circuit").unwrap().scenery.iter().map(|i| i.kind).collect();
            k.dedup();
            k.sort();
            k.dedup();
            k
        };
        assert_eq!(
            kinds(&bare),
            [
                crate::sim::scenery::SceneryKind::Tyres,
                crate::sim::scenery::SceneryKind::Barrier
            ]
        );
        assert_eq!(dressed.fingerprint(), bare.fingerprint());
        let setup = |a: &Assets| a.setup("circuit", &[("coupe", crate::sim::Driver::Bot)], 1).unwrap();
        assert_eq!(setup(&dressed).fingerprint(), setup(&bare).fingerprint());
        // Its rails and tyre walls are part of the race: without them both move.
        let start = text.find("        scenery: [").unwrap();
        let end = start + text[start..].find("        ],\n").unwrap() + "        ],\n".len();
        let stripped = load(format!("{}{}", &text[..start], &text[end..])).unwrap();
        assert!(stripped.track("circuit").unwrap().barriers.is_empty());
        assert!(!dressed.track("circuit").unwrap().barriers.is_empty());
        assert_ne!(dressed.fingerprint(), stripped.fingerprint());
        assert_ne!(setup(&dressed).fingerprint(), setup(&stripped).fingerprint());
        // A bad row is named with the file and the field.
        let err = load(text.replacen("every: 1.3", "every: 0.1", 1))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("circuit.ron") && err.contains("road.scenery[0].every"),
            "{err}"
        );
        let err = load(text.replacen("kind: Tyres", "kind: Statue", 1))
            .unwrap_err()
            .to_string();
        assert!(err.contains("circuit.ron"), "{err}");
    }
}
