//! The materials the viewer offers: the built-in synthetic ones (generated on demand, only the
//! slices a scene needs, cached on disk in the user's cache directory) and materials opened from
//! disk (a package directory, a factorised package, a UTIA-style image folder, a Bonn `.btf` or
//! `.zip` archive) or from bytes in memory (a `.btf` or `.zip` dropped on the web page or
//! fetched from a URL, an image
//! package fetched from a URL); the environment factors of a material the renderer cannot light by
//! an environment (an image material, or factors its sum does not take: their factorisation,
//! made in the background the first time an environment lights them; a built-in's is kept in its
//! cache, and on the web fetched from the site, which ships them:
//! [`MaterialLibrary::write_environment_factors`]);
//! and the environments (the built-in sky, `.hdr` and `.exr` files).

use crate::error::ViewerError;
use btf_core::bc::BlockFormat;
use btf_core::cache::DiskCache;
use btf_core::environment::Environment;
use btf_core::synth::{MaterialKind, SynthSource};
use btf_core::utia_dir::UtiaReadOptions;
use btf_core::{AnyMaterial, Encoding, SliceSource, open_material};
use render::{BtfMaterial, FactorisedMaterial, GltfScene, Material};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Image size of the built-in materials in the native viewer (`--builtin-size` changes it).
pub const BUILTIN_SIZE: u32 = 128;
/// Bump when the generator changes, so old caches are not reused.
const GENERATOR_VERSION: u32 = 1;
/// One ray per pixel for the built-ins: the first picture on a cold cache comes four times
/// sooner than with the generator's default 2 x 2 at 128 pixels.
const BUILTIN_RAYS_PER_PIXEL_SIDE: u32 = 1;

/// Which material (the key of the library's caches).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum MaterialChoice {
    /// A built-in synthetic material.
    Builtin(MaterialKind),
    /// A package directory, a factorised package, a UTIA-style image folder, a Bonn `.zip`
    /// archive or a DFMF `.btf`.
    Path(PathBuf),
    /// A material read from bytes in memory ([`MaterialLibrary::insert_bytes`],
    /// [`MaterialLibrary::insert_package`]), by its name.
    Memory(String),
}

impl MaterialChoice {
    /// A short label.
    pub fn label(&self) -> String {
        match self {
            MaterialChoice::Builtin(k) => k.to_string(),
            MaterialChoice::Path(p) => p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| p.display().to_string()),
            MaterialChoice::Memory(name) => MaterialChoice::Path(PathBuf::from(name)).label(),
        }
    }
}

/// Which environment lights the scene.
#[derive(Clone, Debug, PartialEq)]
pub enum EnvironmentChoice {
    /// None: the lights alone, on black.
    None,
    /// The built-in sky.
    Sky,
    /// An equirectangular `.hdr` or `.exr` file.
    Path(PathBuf),
    /// A file read from bytes (dropped on the web page), by its name.
    Memory(String),
}

impl EnvironmentChoice {
    /// The viewer's default look: the built-in sky. Image materials are drawn at once and lit
    /// by it once factorised (in the background; a built-in's factors are kept in its cache,
    /// and the web page fetches them from the site).
    pub const DEFAULT: EnvironmentChoice = EnvironmentChoice::Sky;

    /// A short label.
    pub fn label(&self) -> String {
        match self {
            EnvironmentChoice::None => "none".into(),
            EnvironmentChoice::Sky => "sky".into(),
            EnvironmentChoice::Path(p) => p
                .file_name()
                .map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into()),
            EnvironmentChoice::Memory(name) => name.clone(),
        }
    }
}

impl std::str::FromStr for EnvironmentChoice {
    type Err = crate::error::ViewerError;

    /// `none`, `sky`, or a path.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(match s {
            "none" => EnvironmentChoice::None,
            "sky" => EnvironmentChoice::Sky,
            "" => {
                return Err(crate::error::ViewerError::InvalidValue(
                    "expected none, sky or the path of an .hdr or .exr file".into(),
                ));
            }
            path => EnvironmentChoice::Path(PathBuf::from(path)),
        })
    }
}

/// Where the built-in materials are cached: `$XDG_CACHE_HOME/btf-viewer` (or the platform's
/// cache directory), overridable with `BTF_VIEWER_CACHE`.
pub fn cache_root() -> PathBuf {
    if let Some(dir) = std::env::var_os("BTF_VIEWER_CACHE") {
        return PathBuf::from(dir);
    }
    dirs::cache_dir()
        .unwrap_or_else(std::env::temp_dir)
        .join("btf-viewer")
}

/// Opens materials once and keeps them (so their GPU residency survives switching back).
pub struct MaterialLibrary {
    /// Where built-ins are cached; `None` generates them in memory (a browser has no disk).
    cache_root: Option<PathBuf>,
    builtin_size: u32,
    opened: HashMap<MaterialChoice, Material>,
    /// Image materials again, block-compressed (a material of its own on the GPU).
    encoded: HashMap<(MaterialChoice, BlockFormat), Material>,
    /// Environments read so far (files, dropped bytes), by name, and the built-in sky.
    environments: HashMap<String, Arc<Environment>>,
    sky: Option<Arc<Environment>>,
    /// Image materials' environment factors, by choice.
    environment_factors: HashMap<MaterialChoice, EnvironmentFactors>,
    /// What the factorising jobs did, for the app's log.
    notes: Vec<(log::Level, String)>,
    /// glTF scenes read so far, by path, or why one could not be.
    scenes: HashMap<PathBuf, Result<Arc<GltfScene>, String>>,
}

/// A material's environment factors: an image BTF's environment sum would need every light slice
/// resident, and the GPU's sum takes only one global basis up to rank 32, so such a material is
/// factorised (rank 16, the factor space of its encoding) and the factors are drawn under the
/// environment instead. A built-in's environment factors are kept in its disk cache and read from
/// there on later starts; the web page fetches the built-ins' from the site.
enum EnvironmentFactors {
    /// Being read or factorised on a thread of its own, or fetched (the web).
    Running {
        result: std::sync::mpsc::Receiver<Result<MadeFactors, ViewerError>>,
        started: web_time::Instant,
    },
    /// Done: the factorised material, or none (the failure is in the notes).
    Done(Option<Material>),
}

/// What a factorising job made, and what it has to say about the cache.
struct MadeFactors {
    factors: btf_core::factor::FactorisedBtf,
    /// How, for the log: "made in", "read from the cache in", "fetched from the site in".
    how: &'static str,
    notes: Vec<(log::Level, String)>,
}

/// How the environment factors are made.
fn factors_options() -> btf_core::factor::CompressOptions {
    btf_core::factor::CompressOptions::default()
}

impl MaterialLibrary {
    /// A library whose built-ins are `size` x `size` (`--builtin-size`; tests use small ones).
    pub fn with_builtin_size(cache_root: PathBuf, size: u32) -> MaterialLibrary {
        MaterialLibrary {
            cache_root: Some(cache_root),
            builtin_size: size,
            opened: HashMap::new(),
            encoded: HashMap::new(),
            environments: HashMap::new(),
            sky: None,
            environment_factors: HashMap::new(),
            notes: Vec::new(),
            scenes: HashMap::new(),
        }
    }

    /// A library that generates its `size` x `size` built-ins in memory and caches nothing.
    pub fn in_memory(size: u32) -> MaterialLibrary {
        MaterialLibrary {
            cache_root: None,
            builtin_size: size,
            opened: HashMap::new(),
            encoded: HashMap::new(),
            environments: HashMap::new(),
            sky: None,
            environment_factors: HashMap::new(),
            notes: Vec::new(),
            scenes: HashMap::new(),
        }
    }

    /// The glTF scene at `path`, read once (what it left out goes to the notes).
    ///
    /// # Errors
    ///
    /// Why it cannot be read (`GltfScene::load`'s error, naming the file), with the stand-in the
    /// viewer shows; kept, so a broken file is read once too.
    pub fn gltf_scene(&mut self, path: &Path) -> Result<Arc<GltfScene>, String> {
        if let Some(read) = self.scenes.get(path) {
            return read.clone();
        }
        let read = match GltfScene::load(path) {
            Ok(g) => {
                let file = path.display();
                for n in &g.notes {
                    self.notes.push((log::Level::Warn, format!("{file}: {n}")));
                }
                self.notes.push((
                    log::Level::Info,
                    format!(
                        "{file}: {} objects, {} lights, {}",
                        g.objects.len(),
                        g.lights.len(),
                        if g.camera.is_some() {
                            "its camera"
                        } else {
                            "a framing camera"
                        }
                    ),
                ));
                Ok(Arc::new(g))
            }
            Err(e) => Err(format!("{e}; showing a default cube")),
        };
        self.scenes.insert(path.to_path_buf(), read.clone());
        read
    }

    /// The material for `choice`, an image material's slices block-compressed in
    /// `block_format` on the GPU (`None`: as stored, RGBA or a block-compressed package's
    /// format; factorised ones are drawn from their factors either way); or
    /// [`Material::Missing`] with the reason it failed.
    pub fn get(&mut self, choice: &MaterialChoice, block_format: Option<BlockFormat>) -> Material {
        let material = self.get_raw(choice);
        let (Material::Btf(btf), Some(format)) = (&material, block_format) else {
            return material;
        };
        self.encoded
            .entry((choice.clone(), format))
            .or_insert_with(|| {
                Material::Btf(BtfMaterial::encoded(
                    btf.name.clone(),
                    btf.source.clone(),
                    btf.uv_scale,
                    Some(format),
                ))
            })
            .clone()
    }

    /// The material to draw for `choice` under an environment: for a material the renderer
    /// cannot light by it (an image material, or factors its sum does not take: per-channel,
    /// clustered, rank above 32), its factorised form once it is made, the material itself until
    /// then. The first call starts the factorisation on a thread of its own, so the first frame
    /// is not delayed. The web has no threads: there a built-in's environment factors are fetched
    /// from the site, and other materials stay unlit by the environment.
    pub fn under_environment(&mut self, choice: &MaterialChoice, material: Material) -> Material {
        let Some(unlit) = Unlit::of(&material) else {
            return material;
        };
        let kept = self.factors_dir(choice);
        let form = self
            .environment_factors
            .entry(choice.clone())
            .or_insert_with(|| start_factors(&unlit, kept, &mut self.notes));
        if let EnvironmentFactors::Running { result, started } = form {
            let done = match result.try_recv() {
                Ok(done) => done,
                Err(std::sync::mpsc::TryRecvError::Empty) => return material,
                Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                    Err(ViewerError::EnvironmentFactors("its job stopped".into()))
                }
            };
            let seconds = started.elapsed().as_secs_f64();
            *form = EnvironmentFactors::Done(match done {
                Ok(made) => {
                    self.notes.extend(made.notes);
                    self.notes.push((
                        log::Level::Info,
                        format!(
                            "'{}' factorised for the environment (rank {}, {} {seconds:.1} s): \
                             lit by it from now on",
                            unlit.name,
                            made.factors.rank(),
                            made.how
                        ),
                    ));
                    Some(Material::Factorised(FactorisedMaterial::new(
                        unlit.name.clone(),
                        Arc::new(made.factors),
                        unlit.uv_scale,
                    )))
                }
                Err(why) => {
                    self.notes.push((
                        log::Level::Warn,
                        format!("'{}' stays unlit by the environment: {why}", unlit.name),
                    ));
                    None
                }
            });
        }
        match form {
            EnvironmentFactors::Done(Some(factorised)) => factorised.clone(),
            _ => material,
        }
    }

    /// True when `choice` has environment factors, made or on its way (so the material being
    /// unlit by the environment meanwhile is expected).
    pub fn has_environment_factors(&self, choice: &MaterialChoice) -> bool {
        match self.environment_factors.get(choice) {
            Some(EnvironmentFactors::Done(factorised)) => factorised.is_some(),
            Some(EnvironmentFactors::Running { .. }) => true,
            None => false,
        }
    }

    /// True while `choice`'s environment factors are being made (the app keeps drawing to show it;
    /// another material's factors, finishing meanwhile, are taken up when that material is next
    /// drawn).
    pub fn factors_pending(&self, choice: &MaterialChoice) -> bool {
        matches!(
            self.environment_factors.get(choice),
            Some(EnvironmentFactors::Running { .. })
        )
    }

    /// What happened to environment factors since the last call, for the log.
    pub fn take_notes(&mut self) -> Vec<(log::Level, String)> {
        std::mem::take(&mut self.notes)
    }

    /// The built-in sky (made once).
    pub fn sky(&mut self) -> Arc<Environment> {
        self.sky
            .get_or_insert_with(|| Arc::new(Environment::sky()))
            .clone()
    }

    /// The environment for `choice` (`None` for none), read once; or why it cannot be read
    /// (failures are not kept: fixing the file and choosing it again works).
    ///
    /// # Errors
    ///
    /// btf-core's message, naming the file, when a path's environment cannot be read or
    /// decoded; "no longer in memory" for a dropped file's environment that is not kept.
    pub fn environment(
        &mut self,
        choice: &EnvironmentChoice,
    ) -> Result<Option<Arc<Environment>>, ViewerError> {
        let key = match choice {
            EnvironmentChoice::None => return Ok(None),
            EnvironmentChoice::Sky => return Ok(Some(self.sky())),
            EnvironmentChoice::Path(p) => p.display().to_string(),
            EnvironmentChoice::Memory(name) => name.clone(),
        };
        if let Some(e) = self.environments.get(&key) {
            return Ok(Some(e.clone()));
        }
        let EnvironmentChoice::Path(path) = choice else {
            return Err(ViewerError::NoLongerInMemory(key));
        };
        let env = Arc::new(Environment::open(path)?);
        self.environments.insert(key, env.clone());
        Ok(Some(env))
    }

    /// Reads an environment from a file's bytes (an `.hdr` or `.exr` dropped on the web page),
    /// keeps it under the file's name and returns its choice.
    ///
    /// # Errors
    ///
    /// btf-core's message, naming `name`, when `bytes` are not a readable image, are too large,
    /// or hold a non-finite or negative value; nothing is kept then.
    pub fn insert_environment_bytes(
        &mut self,
        name: &str,
        bytes: &[u8],
    ) -> Result<EnvironmentChoice, ViewerError> {
        let env = Environment::from_bytes(Path::new(name), bytes)?;
        self.environments.insert(name.to_string(), Arc::new(env));
        Ok(EnvironmentChoice::Memory(name.to_string()))
    }

    /// The material for `choice` as opened.
    fn get_raw(&mut self, choice: &MaterialChoice) -> Material {
        if let Some(m) = self.opened.get(choice) {
            return m.clone();
        }
        let material = match self.open(choice) {
            Ok(m) => m,
            Err(why) => Material::Missing(why.to_string()),
        };
        // Failures are not kept, so fixing the file and opening it again works.
        if !matches!(material, Material::Missing(_)) {
            self.opened.insert(choice.clone(), material.clone());
        }
        material
    }

    /// Reads a material from a file's bytes (the single-file kinds: a Bonn DFMF `.btf`, a Bonn
    /// UBO2003 / ATRIUM `.zip` archive), keeps it under the file's name and returns its choice.
    ///
    /// # Errors
    ///
    /// A message saying so when `name` ends in neither `.btf` nor `.zip`, or btf-core's message
    /// when the bytes cannot be read as that kind.
    pub fn insert_bytes(
        &mut self,
        name: &str,
        bytes: &[u8],
    ) -> Result<MaterialChoice, ViewerError> {
        let path = Path::new(name);
        let choice = MaterialChoice::Memory(name.to_string());
        if btf_core::utia_dir::is_zip(path) {
            let options = UtiaReadOptions::default();
            let images =
                btf_core::utia_dir::UtiaDir::open_zip_bytes(path, bytes.to_vec(), &options)?;
            let material = Material::opened(choice.label(), AnyMaterial::Images(images), 1.0);
            return Ok(self.keep(choice, material));
        }
        let is_btf = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("btf"));
        if !is_btf {
            return Err(ViewerError::NotAMaterialFile(name.to_string()));
        }
        let factors = btf_core::dfmf::import_bytes(path, bytes)?;
        let material = FactorisedMaterial::new(choice.label(), Arc::new(factors), 1.0);
        Ok(self.keep(choice, Material::Factorised(material)))
    }

    /// Opens a package, of images or of factors, from its files' bytes by their names in the
    /// package (a package downloaded by the web page), keeps it under `name` and returns its
    /// choice.
    ///
    /// # Errors
    ///
    /// btf-core's message, naming `name` or a file in it, when the manifest is missing or
    /// unreadable, a file is missing or corrupt, or the data does not fit the manifest.
    pub fn insert_package(
        &mut self,
        name: &str,
        files: HashMap<String, Vec<u8>>,
    ) -> Result<MaterialChoice, ViewerError> {
        let opened = btf_core::open_package_files(Path::new(name), files)?;
        let choice = MaterialChoice::Memory(name.to_string());
        let material = Material::opened(choice.label(), opened, 1.0);
        Ok(self.keep(choice, material))
    }

    fn keep(&mut self, choice: MaterialChoice, material: Material) -> MaterialChoice {
        self.opened.insert(choice.clone(), material);
        choice
    }

    /// The name of built-in `kind`'s cache: it holds everything its slices depend on.
    fn builtin_name(&self, kind: MaterialKind) -> String {
        let layout = kind.default_layout().to_string().replace(':', "_");
        let size = self.builtin_size;
        format!("{kind}-{layout}-{size}-r{BUILTIN_RAYS_PER_PIXEL_SIDE}-v{GENERATOR_VERSION}")
    }

    /// Where built-in `kind` is cached (`None`: generated in memory).
    fn builtin_dir(&self, kind: MaterialKind) -> Option<PathBuf> {
        Some(self.cache_root.as_ref()?.join(self.builtin_name(kind)))
    }

    /// Where `choice`'s environment factors are kept, a factorised package inside the built-in's
    /// cache (its slices' cache names what it was made from); on the web, the same path under
    /// the site's [`WEB_FACTORS_DIR`](crate::web::WEB_FACTORS_DIR), fetched. Materials from disk
    /// have none: their files may change under the same path; `atlas-cli compress` makes a package
    /// that opens factorised at once.
    fn factors_dir(&self, choice: &MaterialChoice) -> Option<PathBuf> {
        let MaterialChoice::Builtin(kind) = choice else {
            return None;
        };
        #[cfg(target_arch = "wasm32")]
        let root = PathBuf::from(crate::web::WEB_FACTORS_DIR);
        #[cfg(not(target_arch = "wasm32"))]
        let root = self.cache_root.clone()?;
        let rank = factors_options().rank;
        Some(
            root.join(self.builtin_name(*kind))
                .join(format!("environment-factors-r{rank}")),
        )
    }

    /// Writes every built-in's environment factors at `size` where a library caching in `root`
    /// keeps it, without their slices (factorised from slices generated in memory, as the cache
    /// would hold them): the factors the web page fetches (`viewer --write-web-factors`, run by
    /// `scripts/web.sh build`). Factors already there are kept; each is written atomically.
    /// Returns a line per built-in.
    ///
    /// # Errors
    ///
    /// The first failure, prefixed by the built-in's name: its slices cannot be generated at
    /// `size`, or factorising them or writing the factors under `root` fails.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn write_environment_factors(root: &Path, size: u32) -> Result<Vec<String>, ViewerError> {
        let library = MaterialLibrary::with_builtin_size(root.into(), size);
        MaterialKind::ALL
            .iter()
            .map(|&kind| {
                let Some(dir) = library.factors_dir(&MaterialChoice::Builtin(kind)) else {
                    return Err(ViewerError::EnvironmentFactors(format!(
                        "{kind}: a library with a cache keeps environment factors, but has none"
                    )));
                };
                if dir.join(btf_core::package::MANIFEST_FILE).is_file() {
                    return Ok(format!("{kind}: kept {}", dir.display()));
                }
                let started = std::time::Instant::now();
                let source = library.builtin_source(kind)?;
                // Generated once and held (80 to 200 MB): the factorisation reads every slice
                // on each of its passes.
                let builtin = |source| ViewerError::Builtin { kind, source };
                let lights = kind
                    .default_layout()
                    .direction_count()
                    .map_err(|e| builtin(e.into()))? as u32;
                let factors = btf_core::Btf::from_source(&source, &(0..lights).collect::<Vec<_>>())
                    .and_then(|slices| {
                        btf_core::factor::compress(&slices, &factors_options(), &|| {})
                    })
                    .and_then(|factors| factors.write(&dir, false))
                    .map_err(builtin)?;
                Ok(format!(
                    "{kind}: factorised in {:.1} s into {}",
                    started.elapsed().as_secs_f64(),
                    factors.display()
                ))
            })
            .collect()
    }

    /// Built-in `kind`'s slices, generated in memory.
    fn builtin_source(&self, kind: MaterialKind) -> Result<SynthSource, ViewerError> {
        let layout = kind.default_layout();
        Ok(SynthSource::new(
            kind,
            1,
            layout.clone(),
            layout,
            self.builtin_size,
            Encoding::Srgb8,
        )
        .map_err(|source| ViewerError::Builtin { kind, source })?
        .with_rays_per_pixel_side(BUILTIN_RAYS_PER_PIXEL_SIDE))
    }

    fn open(&self, choice: &MaterialChoice) -> Result<Material, ViewerError> {
        match choice {
            MaterialChoice::Builtin(kind) => {
                let synth = self.builtin_source(*kind)?;
                let source: Arc<dyn SliceSource + Send + Sync> = match self.builtin_dir(*kind) {
                    Some(dir) => Arc::new(DiskCache::new(Arc::new(synth), dir)?),
                    None => Arc::new(synth),
                };
                Ok(Material::Btf(BtfMaterial::new(
                    kind.to_string(),
                    source,
                    2.0,
                )))
            }
            MaterialChoice::Path(path) => open_path(path),
            MaterialChoice::Memory(name) => Err(ViewerError::NoLongerInMemory(name.clone())),
        }
    }
}

/// A material the renderer cannot light by an environment, as its environment factors are made:
/// its slices (an image material's source, or the reconstruction of factors the GPU's sum does
/// not take) and why it needs one.
// The web reads only the name: it has no thread to factorise on.
#[cfg_attr(target_arch = "wasm32", allow(dead_code))]
struct Unlit {
    name: String,
    source: Arc<dyn SliceSource + Send + Sync>,
    uv_scale: f32,
    why: render::notes::Unlit,
}

impl Unlit {
    fn of(material: &Material) -> Option<Unlit> {
        match material {
            Material::Btf(b) => Some(Unlit {
                name: b.name.clone(),
                source: b.source.clone(),
                uv_scale: b.uv_scale,
                why: render::notes::Unlit::ImageBtf {
                    lights: b
                        .source
                        .info()
                        .light_layout
                        .direction_count()
                        .unwrap_or_default(),
                },
            }),
            Material::Factorised(f) => {
                render::environment_unsupported(&f.btf).map(|factors| Unlit {
                    name: f.name.clone(),
                    source: f.btf.clone(),
                    uv_scale: f.uv_scale,
                    why: render::notes::Unlit::SumNotBuilt { factors },
                })
            }
            _ => None,
        }
    }
}

/// Starts making `unlit`'s environment factors: read from `kept` if a whole one is there, else
/// factorised and written there (atomically) for the next start.
#[cfg(not(target_arch = "wasm32"))]
fn start_factors(
    unlit: &Unlit,
    kept: Option<PathBuf>,
    notes: &mut Vec<(log::Level, String)>,
) -> EnvironmentFactors {
    use btf_core::factor::FactorisedBtf;
    let source = unlit.source.clone();
    let name = unlit.name.clone();
    // A package is whole once its manifest is there (packages are written atomically).
    let cached = kept
        .as_ref()
        .filter(|dir| dir.join(btf_core::package::MANIFEST_FILE).is_file());
    notes.push((
        log::Level::Info,
        match cached {
            Some(_) => format!("reading '{name}' factorised for the environment from the cache"),
            None => format!(
                "factorising '{name}' for the environment in the background ({})",
                unlit.why
            ),
        },
    ));
    let cached = cached.cloned();
    let (send, result) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut notes = Vec::new();
        if let Some(dir) = &cached {
            match FactorisedBtf::open(dir) {
                Ok(factors) => {
                    let _ = send.send(Ok(MadeFactors {
                        factors,
                        how: "read from the cache in",
                        notes,
                    }));
                    return;
                }
                Err(e) => notes.push((
                    log::Level::Warn,
                    format!("'{name}': the cached environment factors are unreadable ({e}); factorising again"),
                )),
            }
        }
        let made =
            btf_core::factor::compress(&*source, &factors_options(), &|| {}).map(|factors| {
                if let Some(dir) = &kept
                    && let Err(e) = factors.write(dir, true)
                {
                    notes.push((
                        log::Level::Warn,
                        format!(
                            "'{name}': the environment factors are not kept for the next start: {e}"
                        ),
                    ));
                }
                MadeFactors {
                    factors,
                    how: "made in",
                    notes,
                }
            });
        // The app may be gone; nothing to tell then.
        let _ =
            send.send(made.map_err(|e| {
                ViewerError::EnvironmentFactors(format!("factorising it failed: {e}"))
            }));
    });
    EnvironmentFactors::Running {
        result,
        started: web_time::Instant::now(),
    }
}

/// The web has no threads to factorise on: a built-in's environment factors are fetched from the
/// site, where `kept` is (`scripts/web.sh build` ships them); other materials stay unlit.
#[cfg(target_arch = "wasm32")]
fn start_factors(
    unlit: &Unlit,
    kept: Option<PathBuf>,
    notes: &mut Vec<(log::Level, String)>,
) -> EnvironmentFactors {
    let Some(dir) = kept else {
        notes.push((
            log::Level::Warn,
            format!(
                "'{}' is not factorised for the environment on the web (no threads): open a \
                 factorised package to light it by the environment",
                unlit.name
            ),
        ));
        return EnvironmentFactors::Done(None);
    };
    notes.push((
        log::Level::Info,
        format!(
            "fetching '{}' factorised for the environment from the site",
            unlit.name
        ),
    ));
    let url = dir.to_string_lossy().into_owned();
    let (send, result) = std::sync::mpsc::channel();
    wasm_bindgen_futures::spawn_local(async move {
        let made = match crate::web::fetch_package(&url).await {
            Ok(files) => btf_core::factor::FactorisedBtf::from_files(&dir, files).map_err(|e| {
                ViewerError::EnvironmentFactors(format!("the site's form is unreadable: {e}"))
            }),
            Err(e) => Err(ViewerError::EnvironmentFactors(format!(
                "the site has no environment factors of it ({e}; scripts/web.sh build ships the built-ins' at \
                 {} x {})",
                crate::web::WEB_BUILTIN_SIZE,
                crate::web::WEB_BUILTIN_SIZE
            ))),
        };
        let _ = send.send(made.map(|factors| MadeFactors {
            factors,
            how: "fetched from the site in",
            notes: Vec::new(),
        }));
    });
    EnvironmentFactors::Running {
        result,
        started: web_time::Instant::now(),
    }
}

/// A material of any kind (`btf_core::open_material`): factorised packages and Bonn `.btf` files
/// are drawn from their factors (every light resident), image packages, UTIA-style folders and
/// Bonn's zip archives stream their light slices.
///
/// # Errors
///
/// btf-core's message from [`open_material`], naming the path and what is wrong, when `path`
/// cannot be found or read, is not a material, or its files are corrupt.
pub fn open_path(path: &Path) -> Result<Material, ViewerError> {
    let name = MaterialChoice::Path(path.to_path_buf()).label();
    let material = open_material(path, &UtiaReadOptions::default())?;
    Ok(Material::opened(name, material, 1.0))
}
