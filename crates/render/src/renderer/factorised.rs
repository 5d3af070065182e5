//! Factorised BTFs (global, clustered, quantised, per channel): their material bind group
//! layout and every light resident as factors, uploaded once per material; the per-frame tap
//! threshold and the fitted mode's moment map; the program, specialisation and bind group an
//! object in one is drawn with.

use super::{Binding, Renderer};
use crate::error::RenderError;
use crate::factorised::GpuFactorised;
use crate::gpu_data::{Specialisation, bindings as b, environment_code};
use crate::notes::{EnvironmentLight, MaterialKind, Note, Unlit};
use crate::pipelines;
use crate::scene::{FactorisedMaterial, Material, MaterialId, RenderOptions, Scene};
use crate::shaders::Program;
use btf_core::environment::EnvironmentMode;
use btf_core::{AngularMode, SpatialFilter};
use std::collections::HashMap;
use std::sync::Arc;

/// The factorised BTFs on the GPU: group 2 of [`Program::Factorised`] and each material's
/// factors (or why it could not be uploaded, not retried).
pub(super) struct FactorisedBtfs {
    /// Group 2 of the factorised program.
    pub(super) layout: wgpu::BindGroupLayout,
    /// Each material seen, by id.
    pub(super) gpu: HashMap<MaterialId, Result<GpuFactorised, RenderError>>,
}

impl FactorisedBtfs {
    pub(super) fn new(device: &wgpu::Device) -> FactorisedBtfs {
        let uint = wgpu::TextureSampleType::Uint;
        let d2 = wgpu::TextureViewDimension::D2;
        let layout = pipelines::layout(
            device,
            "factorised material",
            &[
                pipelines::uniform(b::FACTOR_PARAMS, wgpu::ShaderStages::FRAGMENT),
                pipelines::texture_array(b::FACTOR_LOOKUP_MAPS, uint),
                pipelines::texture(b::FACTOR_COEFFICIENTS, uint, d2),
                pipelines::texture_array(
                    b::FACTOR_SPATIAL_MAPS,
                    wgpu::TextureSampleType::Float { filterable: true },
                ),
                pipelines::sampler(b::FACTOR_SAMPLER),
                pipelines::texture(b::FACTOR_CLUSTER_MAP, uint, d2),
                pipelines::texture(
                    b::FACTOR_QUADRATURE,
                    wgpu::TextureSampleType::Float { filterable: false },
                    d2,
                ),
            ],
        );
        FactorisedBtfs {
            layout,
            gpu: HashMap::new(),
        }
    }
}

impl Renderer {
    /// Uploads each factorised material of `scene` the first time it is seen, and sets what the
    /// frame's options change.
    pub(super) fn prepare_factorised(&mut self, scene: &Scene) {
        let tau = scene.options.tap_threshold;
        // Fitted mode with interpolated views reads the blended moment map.
        let fitted_interpolated = scene
            .environment
            .as_ref()
            .is_some_and(|e| e.light.mode == EnvironmentMode::Fitted)
            && scene.options.sampling.view == AngularMode::Interpolated;
        for object in &scene.objects {
            if let Material::Factorised(m) = &object.material {
                if !self.factorised.gpu.contains_key(&m.id()) {
                    let budget = scene.options.slice_budget_bytes;
                    let result =
                        GpuFactorised::new(&self.ctx.device, &self.ctx.queue, m.clone(), budget);
                    match &result {
                        Err(e) => self.log(Note::MaterialFailed {
                            material: m.name.clone(),
                            error: e.to_string(),
                        }),
                        Ok(gpu) => {
                            if let Some(what) = gpu.fallback.clone() {
                                self.log(Note::Substituted {
                                    material: m.name.clone(),
                                    what,
                                });
                            }
                        }
                    }
                    self.factorised.gpu.insert(m.id(), result);
                }
                if let Some(Ok(f)) = self.factorised.gpu.get_mut(&m.id()) {
                    f.set_tap_threshold(&self.ctx.device, &self.ctx.queue, tau);
                    if fitted_interpolated {
                        f.ensure_moment_map(&self.ctx.device, &self.ctx.queue);
                    }
                }
            }
        }
    }

    /// How an object in factorised material `m` is drawn; `None` where the material is not on
    /// the GPU (its error was logged when it was uploaded).
    pub(super) fn factorised_binding(
        &mut self,
        m: &Arc<FactorisedMaterial>,
        options: &RenderOptions,
        environment: Option<EnvironmentMode>,
        common: Specialisation,
    ) -> Option<Binding> {
        // The factor maps have no mips: trilinear is bilinear there.
        let spatial = match options.sampling.spatial {
            SpatialFilter::Trilinear => SpatialFilter::Bilinear,
            s => s,
        };
        let sampler = self.sampler(spatial);
        if let Some(Ok(gpu)) = self.factorised.gpu.get_mut(&m.id()) {
            let group =
                gpu.bind_group(&self.ctx.device, &self.factorised.layout, &sampler, spatial);
            let unsupported = environment.and(gpu.environment_unsupported());
            let spec = Specialisation {
                sampling: super::sampling_codes(options, spatial),
                factors: Some(crate::factorised::factor_codes(&m.btf)),
                environment: match unsupported {
                    None => environment_code(environment),
                    Some(_) => environment_code(None),
                },
                ..common
            };
            if environment.is_some() {
                let lights = m.btf.light_layout().len();
                let light = match &unsupported {
                    None if environment == Some(EnvironmentMode::Fitted) => {
                        EnvironmentLight::Fitted { lights }
                    }
                    None => EnvironmentLight::Summed { lights },
                    Some(factors) => {
                        EnvironmentLight::Unlit(Unlit::SumNotBuilt { factors: *factors })
                    }
                };
                self.environment_light.insert(m.id(), light);
            }
            if let Some(factors) = unsupported {
                self.log(Note::UnlitByEnvironment {
                    material: m.name.clone(),
                    why: Unlit::SumNotBuilt { factors },
                });
            }
            return Some(Binding {
                program: Program::Factorised,
                specialisation: spec,
                bind_group: group,
            });
        }
        self.log(Note::MaterialUnavailable {
            material: m.name.clone(),
            kind: MaterialKind::Factorised,
        });
        None
    }
}
