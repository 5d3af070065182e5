// Decodes a DFMF .btf file with the reference loader of the btf-extractor Python package
// (btf_extractor/c_ext/btf.hh, "Free BTF Library", MIT, (c) 2016 Zdravko Velinov) and prints
// every direction and every texel, for tests/dfmf_reference.rs to compare against btf-core.
// Built and run by scripts/dfmf-reference.sh.
#include <cstdint>
#include <cstdio>
#include <cstring>
#define BTF_IMPLEMENTATION
#include "btf.hh"

int main(int argc, char **argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: %s FILE.btf\n", argv[0]);
        return 2;
    }
    BTF *btf = LoadBTF(argv[1], nullptr);
    if (!btf) {
        std::fprintf(stderr, "%s: LoadBTF refused the file\n", argv[1]);
        return 1;
    }
    std::printf("# btf-extractor 1.7.0 btf.hh: lights views width height\n");
    std::printf("size %u %u %u %u\n", btf->LightCount, btf->ViewCount, btf->Width, btf->Height);
    for (uint32_t i = 0; i < btf->LightCount; ++i)
        std::printf("light %u %.9g %.9g %.9g\n", i, btf->Lights[i].x, btf->Lights[i].y, btf->Lights[i].z);
    for (uint32_t i = 0; i < btf->ViewCount; ++i)
        std::printf("view %u %.9g %.9g %.9g\n", i, btf->Views[i].x, btf->Views[i].y, btf->Views[i].z);
    for (uint32_t l = 0; l < btf->LightCount; ++l)
        for (uint32_t v = 0; v < btf->ViewCount; ++v)
            for (uint32_t y = 0; y < btf->Height; ++y)
                for (uint32_t x = 0; x < btf->Width; ++x) {
                    Spectrum s = BTFFetchSpectrum(btf, l, v, x, y);
                    std::printf("texel %u %u %u %u %.9g %.9g %.9g\n", l, v, x, y, s.x, s.y, s.z);
                }
    DestroyBTF(btf);
    delete btf;
    return 0;
}
