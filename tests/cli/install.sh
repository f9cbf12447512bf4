# make install's layout works for a user: the library, the umbrella header,
# a relocatable pkg-config file, the man page, fes itself and its data.
source "$(dirname "$0")/lib.bash"
build=$(dirname "$FES_BIN")
expect_ok cmake --install "$build" --prefix "$SCRATCH/inst"
for f in lib/libfes.a include/fes/fes.h include/fes/sim.h lib/pkgconfig/fes.pc \
         share/man/man1/fes.1 bin/fes share/fes/data/virtual-subject/manifest.json; do
  [[ -e $SCRATCH/inst/$f ]] || fail "not installed: $f"
done
cat >use.c <<'C'
#include <stdio.h>
#include <fes/fes.h>
#include <jansson.h>
int main(void)
{
    fes_params p;
    fes_params_preset("paper", &p);
    /* the model file's writer hands back jansson's own json_t */
    json_t *m = fes_model_json(&p);
    if (!m || !json_is_object(json_object_get(m, "params")))
        return 1;
    json_decref(m);
    fes_train *t = fes_train_alloc();
    fes_train_add_cft(t, 30, 1000, NULL);
    double T = 500, F;
    int rc = fes_sim_eval(&p, t, 0, &T, 1, &F, NULL, NULL);
    fes_train_free(t);
    printf("%.3f\n", F);
    return rc != FES_OK;
}
C
flags=$(PKG_CONFIG_PATH=$SCRATCH/inst/lib/pkgconfig pkg-config --cflags --libs --static fes) ||
  fail "pkg-config does not find fes"
# a sanitizer build installs an instrumented library: link the runtime too
san=${FES_SANITIZE:+-fsanitize=$FES_SANITIZE}
expect_ok cc -std=c11 -Wall -Wextra -Wpedantic -Werror use.c $flags $san -o use
expect_ok ./use
grep -Eq '^12[0-9]\.[0-9]{3}$' out.txt || fail "the installed library computed $(cat out.txt)"
grep -q '^\.TH FES 1' "$SCRATCH/inst/share/man/man1/fes.1" || fail "fes.1 is not a man page"
if command -v man >/dev/null; then
  MANPATH=$SCRATCH/inst/share/man man -P cat fes 2>/dev/null | grep -q "fes simulate" || fail "man fes"
fi
expect_ok "$SCRATCH/inst/bin/fes" --version
finish
