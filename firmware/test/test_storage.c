/* EEPROM storage: empty board, save/load, alternate slots, a power cut at every byte of a
 * commit, corrupt images. */
#include "check.h"
#include "fake_board.h"

#include "storage.h"

static uint16_t make_table(uint8_t *buf, int32_t base, uint8_t joints)
{
    gait_table_t t;
    uint8_t p, j;
    memset(&t, 0, sizeof t);
    t.protocol = GT_PROTO_DXL2;
    t.n_joints = joints;
    t.n_poses = 8;
    t.goal_size = 4;
    t.goal_addr = 116;
    t.pose_ms = 333;
    t.baud = 1000000;
    for (j = 0; j < joints; j++)
        t.ids[j] = (uint8_t)(j + 1);
    for (p = 0; p < 8; p++)
        for (j = 0; j < joints; j++)
            t.ticks[p][j] = base + 10 * p + j;
    return gt_serialise(&t, buf, GT_MAX_BYTES);
}

static void test_empty(void)
{
    fake_t f;
    gait_table_t g;
    store_info_t info;
    fake_init(&f);
    info = store_load(&f.board.storage, &g);
    CHECK_EQ(info.state, STORE_NONE);
    memset(f.eeprom, 0, sizeof f.eeprom); /* what an EEMEM section full of zeros leaves */
    info = store_load(&f.board.storage, &g);
    CHECK_EQ(info.state, STORE_CORRUPT);
}

static void test_save_load_alternate(void)
{
    fake_t f;
    gait_table_t g;
    uint8_t a[GT_MAX_BYTES], b[GT_MAX_BYTES];
    uint16_t na = make_table(a, 1000, 12), nb = make_table(b, 2000, 8);
    store_info_t info, cur;
    fake_init(&f);
    cur = store_load(&f.board.storage, &g);
    CHECK(store_save(&f.board.storage, &cur, a, na));
    CHECK_EQ(cur.slot, 0);
    info = store_load(&f.board.storage, &g);
    CHECK_EQ(info.state, STORE_OK);
    CHECK_EQ(info.slot, 0);
    CHECK_EQ(g.ticks[7][11], 1000 + 70 + 11);
    CHECK(store_save(&f.board.storage, &cur, b, nb));
    CHECK_EQ(cur.slot, 1);
    info = store_load(&f.board.storage, &g);
    CHECK_EQ(info.slot, 1);
    CHECK_EQ(info.generation, 2);
    CHECK_EQ(g.n_joints, 8);
    CHECK_EQ(g.ticks[3][2], 2000 + 30 + 2);
    CHECK(store_save(&f.board.storage, &cur, a, na)); /* third: back to slot 0 */
    info = store_load(&f.board.storage, &g);
    CHECK_EQ(info.slot, 0);
    CHECK_EQ(info.generation, 3);
    CHECK_EQ(g.n_joints, 12);
}

/* Cut the power after every possible number of EEPROM writes of the second commit: the
 * board then boots with the first gait, or (once every byte is in) the second, never none. */
static void test_power_cut_every_byte(void)
{
    fake_t f;
    gait_table_t g;
    uint8_t a[GT_MAX_BYTES], b[GT_MAX_BYTES];
    uint16_t na = make_table(a, 1000, 12), nb = make_table(b, 2000, 12);
    uint8_t before[FAKE_EEPROM];
    store_info_t cur, info;
    long full, cut, old_seen = 0, new_seen = 0, other = 0;
    fake_init(&f);
    cur = store_load(&f.board.storage, &g);
    CHECK(store_save(&f.board.storage, &cur, a, na));
    memcpy(before, f.eeprom, sizeof before);
    f.writes = 0;
    CHECK(store_save(&f.board.storage, &cur, b, nb));
    full = f.writes;
    CHECK_EQ(full, 2 + nb + 14 + 2);
    for (cut = 0; cut <= full; cut++) {
        store_info_t c = {STORE_OK, 0, 1, 0};
        memcpy(f.eeprom, before, sizeof before);
        f.writes = 0;
        f.cut_after = cut;
        c = store_load(&f.board.storage, &g);
        (void)store_save(&f.board.storage, &c, b, nb);
        f.cut_after = -1;
        info = store_load(&f.board.storage, &g); /* the reboot */
        if (info.state == STORE_OK && g.ticks[0][0] == 1000 && info.slot == 0)
            old_seen++;
        else if (info.state == STORE_OK && g.ticks[0][0] == 2000 && info.slot == 1)
            new_seen++;
        else
            other++;
        if (cut < full)
            CHECK(info.slot == 0 && g.ticks[0][0] == 1000); /* until the last byte: the old gait */
        /* the old slot is never touched by the new commit */
        CHECK_MEM(f.eeprom, before, STORE_SLOT_BYTES, "slot 0 intact");
    }
    CHECK_EQ(other, 0);
    CHECK_EQ(old_seen, full);
    CHECK_EQ(new_seen, 1);
}

/* A flipped bit anywhere in the newer slot: the older gait plays. Both bad: corrupt. */
static void test_corrupt(void)
{
    fake_t f;
    gait_table_t g;
    uint8_t a[GT_MAX_BYTES], b[GT_MAX_BYTES];
    uint16_t na = make_table(a, 1000, 4), nb = make_table(b, 2000, 4);
    uint8_t good[FAKE_EEPROM];
    store_info_t cur, info;
    uint16_t i, fallbacks = 0;
    fake_init(&f);
    cur = store_load(&f.board.storage, &g);
    CHECK(store_save(&f.board.storage, &cur, a, na));
    CHECK(store_save(&f.board.storage, &cur, b, nb));
    memcpy(good, f.eeprom, sizeof good);
    for (i = 0; i < STORE_HEADER_BYTES + nb; i++) {
        if (i == 3 || (i >= 12 && i < STORE_HEADER_BYTES))
            continue; /* reserved header bytes carry nothing */
        memcpy(f.eeprom, good, sizeof good);
        f.eeprom[STORE_SLOT_BYTES + i] ^= 0x10;
        info = store_load(&f.board.storage, &g);
        if (info.state == STORE_OK && info.slot == 0 && g.ticks[0][0] == 1000)
            fallbacks++;
    }
    CHECK_EQ(fallbacks, STORE_HEADER_BYTES + nb - 5);
    memcpy(f.eeprom, good, sizeof good);
    f.eeprom[STORE_HEADER_BYTES + 20] ^= 1;
    f.eeprom[STORE_SLOT_BYTES + STORE_HEADER_BYTES + 20] ^= 1;
    info = store_load(&f.board.storage, &g);
    CHECK_EQ(info.state, STORE_CORRUPT);
}

int main(void)
{
    test_empty();
    test_save_load_alternate();
    test_power_cut_every_byte();
    test_corrupt();
    return check_report("test_storage");
}
