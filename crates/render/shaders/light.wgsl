// Lights (btf-core light.rs): the direction towards a light and the radiance arriving from it,
// and the view direction.

// Direction towards the light from `p` (world, unit) and the radiance arriving there.
struct Incoming {
    direction: vec3<f32>,
    radiance: vec3<f32>,
}

fn incoming(light: Light, p: vec3<f32>) -> Incoming {
    var i: Incoming;
    if light.kind == LIGHT_DIRECTIONAL {
        i.direction = normalize(-light.position_or_direction.xyz);
        i.radiance = light.radiance.rgb;
        return i;
    }
    let to_light = light.position_or_direction.xyz - p;
    let d2 = max(dot(to_light, to_light), 1e-8);
    i.direction = to_light * inverseSqrt(d2);
    var falloff = 1.0 / d2;
    if light.kind == LIGHT_SPOT {
        let c = dot(-i.direction, normalize(light.spot_direction.xyz));
        falloff = falloff * smoothstep(light.cos_outer, light.cos_inner, c);
    }
    i.radiance = light.radiance.rgb * falloff;
    return i;
}

fn view_direction(world_position: vec3<f32>) -> vec3<f32> {
    var origin = world_position;
    if frame.simple_view_origin.w > 0.5 {
        origin = frame.simple_view_origin.xyz;
    }
    return normalize(frame.camera_position.xyz - origin);
}
