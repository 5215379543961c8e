/*
 * drive_recorded: drives recorded trials through the C API of the graspbag run time and prints
 * each decision and event as a line (bindings/c/tests/drive_recorded.rs builds and runs it).
 *
 *   drive_recorded FILE
 *
 * FILE is text, one record a line, fields separated by spaces; blank lines and lines starting
 * with '#' are ignored:
 *
 *   policy SPEC
 *       The run time's policy, once, first: native, explore, always:T1 … always:T12, or the path
 *       of a policy.json (the rest of the line).
 *   begin TRIAL_ID SEED FIRST
 *       Begins a trial; SEED is the session seed (graspbag simulate --seed); FIRST is "-" (the
 *       policy chooses) or the imposed first controller: T1, T2, 12 or T12.
 *   probe K  F IN X Y Z NX NY NZ FORCE  F IN X Y Z NX NY NZ FORCE  F IN X Y Z NX NY NZ FORCE
 *       The trial's probe K: for each finger F (T, 1 or 2) whether it is in contact (IN, 0 or 1),
 *       its position (m), its outward normal and its normal force (N), in the hand frame.
 *       Numbers in C's strtod syntax (a shortest round-trip decimal reads back bit for bit).
 *
 * Output, one line each, in the order the run time returns them:
 *
 *   STARTED trial=N probe=0
 *   ACTIVATED trial=N probe=K set=S
 *   step trial=N probe=K active=S epsilon=E epsilon_dot=D converged=0|1 action=A set=S
 *        commands=C [F:dx,dy,dz]...                                          (one line)
 *   CONVERGED trial=N probe=K set=S
 *   ENDED trial=N probe=K end_reason=R mu0=M score=X
 *   error line=L status=S MESSAGE
 *
 * where a step's events (CONVERGED, ACTIVATED) follow its step line and ENDED follows the step
 * that ended the trial (gb_runtime_finish is called then). Reals are printed with %.17g (they
 * read back bit for bit). A bad record gets an error line and the program goes on; it exits 1
 * when any record was bad, 2 when FILE cannot be read or the policy is not given or refused.
 */
#define _POSIX_C_SOURCE 200809L /* strtok_r */

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "graspbag_runtime.h"

#define MAX_LINE 4096

static int finger_of(const char *token, uint32_t *finger) {
    if (strcmp(token, "T") == 0) {
        *finger = GB_FINGER_T;
    } else if (strcmp(token, "1") == 0) {
        *finger = GB_FINGER_F1;
    } else if (strcmp(token, "2") == 0) {
        *finger = GB_FINGER_F2;
    } else {
        return 0;
    }
    return 1;
}

static const char *finger_name(GbFinger finger) {
    switch (finger) {
    case GB_FINGER_T:
        return "T";
    case GB_FINGER_F1:
        return "1";
    case GB_FINGER_F2:
        return "2";
    }
    return "?";
}

static const char *set_name(GbContactSet set) {
    const char *name = gb_contact_set_name((uint32_t)set);
    return name != NULL ? name : "none";
}

/* The next space-separated token of *cursor, or NULL at the end of the line. */
static char *next_token(char **cursor) {
    char *token = strtok_r(NULL, " \t\r\n", cursor);
    return token;
}

static int parse_u64(const char *token, unsigned long long *out) {
    char *end = NULL;
    if (token == NULL || *token == '-') {
        return 0;
    }
    errno = 0;
    *out = strtoull(token, &end, 10);
    return errno == 0 && end != token && *end == '\0';
}

static int parse_double(const char *token, double *out) {
    char *end = NULL;
    if (token == NULL) {
        return 0;
    }
    *out = strtod(token, &end);
    return end != token && *end == '\0';
}

static void print_event(const GbEvent *event) {
    const char *kind = gb_event_name((uint32_t)event->kind);
    switch (event->kind) {
    case GB_EVENT_KIND_STARTED:
        printf("%s trial=%u probe=%u\n", kind, event->trial_id, event->probe_index);
        break;
    case GB_EVENT_KIND_ACTIVATED:
    case GB_EVENT_KIND_CONVERGED:
        printf("%s trial=%u probe=%u set=%s\n", kind, event->trial_id, event->probe_index,
               set_name(event->contact_set));
        break;
    case GB_EVENT_KIND_ENDED:
        printf("%s trial=%u probe=%u end_reason=%s mu0=%.17g score=%.17g\n", kind,
               event->trial_id, event->probe_index,
               gb_end_reason_name((uint32_t)event->end_reason), event->mu0, event->score);
        break;
    }
}

static int bad_line(long line, GbStatus status, const char *message) {
    printf("error line=%ld status=%d %s\n", line, (int)status, message);
    return 1;
}

/* Parses "probe K ..." after its keyword into *k and contacts; 0 when it is malformed. */
static int parse_probe(char **cursor, unsigned long long *k, GbContact contacts[GB_FINGERS]) {
    if (!parse_u64(next_token(cursor), k)) {
        return 0;
    }
    for (size_t i = 0; i < GB_FINGERS; i++) {
        const char *finger = next_token(cursor);
        unsigned long long in_contact = 0;
        double values[7];
        if (finger == NULL || !finger_of(finger, &contacts[i].finger) ||
            !parse_u64(next_token(cursor), &in_contact) || in_contact > 1) {
            return 0;
        }
        for (size_t v = 0; v < 7; v++) {
            if (!parse_double(next_token(cursor), &values[v])) {
                return 0;
            }
        }
        contacts[i].in_contact = in_contact == 1;
        memcpy(contacts[i].position, values, sizeof contacts[i].position);
        memcpy(contacts[i].normal, values + 3, sizeof contacts[i].normal);
        contacts[i].normal_force = values[6];
    }
    return next_token(cursor) == NULL;
}

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: drive_recorded FILE\n");
        return 2;
    }
    FILE *input = fopen(argv[1], "r");
    if (input == NULL) {
        fprintf(stderr, "%s: %s\n", argv[1], strerror(errno));
        return 2;
    }
    GbRuntime *hand = NULL;
    char line[MAX_LINE];
    long number = 0;
    int bad = 0;
    while (fgets(line, sizeof line, input) != NULL) {
        number++;
        if (strchr(line, '\n') == NULL && !feof(input)) {
            bad |= bad_line(number, GB_STATUS_ERROR_ARGUMENT, "line too long");
            int c;
            while ((c = fgetc(input)) != EOF && c != '\n') {
            }
            continue;
        }
        char *cursor = NULL;
        char *keyword = strtok_r(line, " \t\r\n", &cursor);
        if (keyword == NULL || keyword[0] == '#') {
            continue;
        }
        if (strcmp(keyword, "policy") == 0) {
            char *spec = strtok_r(NULL, "\r\n", &cursor);
            if (hand != NULL || spec == NULL) {
                fprintf(stderr, "%s:%ld: one policy line, first\n", argv[1], number);
                return 2;
            }
            GbStatus status = gb_runtime_new(spec, &hand);
            if (status != GB_STATUS_OK) {
                fprintf(stderr, "%s:%ld: %s\n", argv[1], number, gb_last_error());
                return 2;
            }
            continue;
        }
        if (hand == NULL) {
            fprintf(stderr, "%s:%ld: no policy line before it\n", argv[1], number);
            return 2;
        }
        if (strcmp(keyword, "begin") == 0) {
            unsigned long long trial_id = 0;
            unsigned long long seed = 0;
            uint32_t first = GB_CONTACT_SET_NONE;
            const char *id_token = next_token(&cursor);
            const char *seed_token = next_token(&cursor);
            const char *first_token = next_token(&cursor);
            int ok = parse_u64(id_token, &trial_id) && trial_id <= UINT32_MAX &&
                     parse_u64(seed_token, &seed) && first_token != NULL &&
                     next_token(&cursor) == NULL;
            if (ok && strcmp(first_token, "-") != 0) {
                ok = 0;
                for (uint32_t s = GB_CONTACT_SET_T1; s <= GB_CONTACT_SET_T12; s++) {
                    if (strcmp(first_token, gb_contact_set_name(s)) == 0) {
                        first = s;
                        ok = 1;
                    }
                }
            }
            if (!ok) {
                bad |= bad_line(number, GB_STATUS_ERROR_ARGUMENT,
                                "expected: begin TRIAL_ID SEED FIRST (- or T1, T2, 12, T12)");
                continue;
            }
            GbBegun begun;
            GbStatus status = gb_runtime_begin(hand, (uint32_t)trial_id, seed, first, &begun);
            if (status != GB_STATUS_OK) {
                bad |= bad_line(number, status, gb_last_error());
                continue;
            }
            for (uint32_t e = 0; e < begun.n_events; e++) {
                print_event(&begun.events[e]);
            }
        } else if (strcmp(keyword, "probe") == 0) {
            unsigned long long k = 0;
            GbContact contacts[GB_FINGERS];
            if (!parse_probe(&cursor, &k, contacts)) {
                bad |= bad_line(number, GB_STATUS_ERROR_ARGUMENT,
                                "expected: probe K and 3 x (F IN X Y Z NX NY NZ FORCE)");
                continue;
            }
            GbStep step;
            GbStatus status = gb_runtime_step(hand, contacts, GB_FINGERS, &step);
            if (status != GB_STATUS_OK) {
                bad |= bad_line(number, status, gb_last_error());
                continue;
            }
            if (step.probe_index != k) {
                bad |= bad_line(number, GB_STATUS_ERROR_ARGUMENT,
                                "the run time took it as another probe (see the step line)");
            }
            printf("step trial=%u probe=%u active=%s epsilon=%.17g epsilon_dot=%.17g "
                   "converged=%d action=%s set=%s commands=%u",
                   step.trial_id, step.probe_index, set_name(step.active_set),
                   step.epsilon, step.epsilon_dot, step.converged ? 1 : 0,
                   gb_action_name((uint32_t)step.action), set_name(step.contact_set),
                   step.n_commands);
            for (uint32_t c = 0; c < step.n_commands; c++) {
                const GbCommand *command = &step.commands[c];
                printf(" %s:%.17g,%.17g,%.17g", finger_name(command->finger),
                       command->displacement[0], command->displacement[1],
                       command->displacement[2]);
            }
            printf("\n");
            for (uint32_t e = 0; e < step.n_events; e++) {
                print_event(&step.events[e]);
            }
            if (step.end_reason != GB_END_REASON_NONE) {
                GbEvent ended;
                status = gb_runtime_finish(hand, &ended);
                if (status != GB_STATUS_OK) {
                    bad |= bad_line(number, status, gb_last_error());
                    continue;
                }
                print_event(&ended);
            }
        } else {
            bad |= bad_line(number, GB_STATUS_ERROR_ARGUMENT,
                            "expected a record: policy, begin or probe");
        }
    }
    int read_error = ferror(input);
    fclose(input);
    gb_runtime_free(hand);
    if (read_error) {
        fprintf(stderr, "%s: read error\n", argv[1]);
        return 2;
    }
    return bad ? 1 : 0;
}
