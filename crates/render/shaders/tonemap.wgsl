// Tone mapping and the sRGB encoding, the GPU twin of btf-core tonemap.rs.

fn sanitize(x: f32) -> f32 {
    // NaN fails both comparisons and becomes 0.
    if x > 0.0 {
        return min(x, 3.0e38);
    }
    return 0.0;
}

fn srgb_encode(linear: f32) -> f32 {
    let x = min(sanitize(linear), 1.0);
    if x <= 0.0031308 {
        return 12.92 * x;
    }
    return 1.055 * pow(x, 1.0 / 2.4) - 0.055;
}

fn hejl_burgess_dawson(x: f32) -> f32 {
    let c = max(sanitize(x) - 0.004, 0.0);
    if c > 1e6 {
        return 1.0;
    }
    return clamp(c * (6.2 * c + 0.5) / (c * (6.2 * c + 1.7) + 0.06), 0.0, 1.0);
}

fn rrt_odt(v: f32) -> f32 {
    if v > 1e6 {
        return 1.0 / 0.983729;
    }
    let a = v * (v + 0.0245786) - 0.000090537;
    let b = v * (0.983729 * v + 0.432951) + 0.238081;
    return a / b;
}

fn aces_fitted(rgb: vec3<f32>) -> vec3<f32> {
    let c = vec3<f32>(sanitize(rgb.r), sanitize(rgb.g), sanitize(rgb.b));
    let v = vec3<f32>(
        0.59719 * c.r + 0.35458 * c.g + 0.04823 * c.b,
        0.07600 * c.r + 0.90834 * c.g + 0.01566 * c.b,
        0.02840 * c.r + 0.13383 * c.g + 0.83777 * c.b,
    );
    let w = vec3<f32>(rrt_odt(v.r), rrt_odt(v.g), rrt_odt(v.b));
    let o = vec3<f32>(
        1.60475 * w.r - 0.53108 * w.g - 0.07367 * w.b,
        -0.10208 * w.r + 1.10813 * w.g - 0.00605 * w.b,
        -0.00327 * w.r - 0.07276 * w.g + 1.07602 * w.b,
    );
    return vec3<f32>(min(sanitize(o.r), 1.0), min(sanitize(o.g), 1.0), min(sanitize(o.b), 1.0));
}

fn tone_map(rgb: vec3<f32>) -> vec3<f32> {
    let e = sanitize(frame.exposure);
    let s = vec3<f32>(sanitize(sanitize(rgb.r) * e), sanitize(sanitize(rgb.g) * e), sanitize(sanitize(rgb.b) * e));
    if TONE_MAP == TONE_HEJL {
        return vec3<f32>(hejl_burgess_dawson(s.r), hejl_burgess_dawson(s.g), hejl_burgess_dawson(s.b));
    }
    var m = s;
    if TONE_MAP == TONE_ACES {
        m = aces_fitted(s);
    }
    return vec3<f32>(srgb_encode(m.r), srgb_encode(m.g), srgb_encode(m.b));
}
